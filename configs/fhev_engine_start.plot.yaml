# Plot layout of the FHEV engine start (seed 000 Fig. 11: the mode switch electric drive -> hybrid),
# drawn by `rig plot LOG` for runs of fhev_engine_start.yaml and of the configs listed below.
# Schema: rig/plot.py (panels of title, quantity, series of ref "M.S|node:n.port", label, step, optional).
configs: [fhev_plant.yaml]
panels:
  - title: Speeds
    quantity: speed
    series:
      - {ref: "ECM_Engine.Eng_Speed|node:powertrain.engine_speed_rpm", label: engine}
      - {ref: "ISG_Feedback.ISG_SpeedActual|node:powertrain.isg_speed_rpm", label: ISG}
      - {ref: "RIG_Vehicle.Veh_Speed|node:powertrain.vehicle_speed_kmh", label: vehicle}
  - title: Torques
    quantity: torque
    series:
      - {ref: "ECM_Engine.Eng_Torque|node:powertrain.engine_torque_nm", label: engine}
      - {ref: "ISG_Feedback.ISG_TorqueActual|node:powertrain.isg_torque_nm", label: ISG}
      - {ref: "node:powertrain.clutch_torque_nm", label: clutch}
      - {ref: "RIG_Driver.Drv_TorqueRequest|node:driver.torque_nm", label: driver request}
  - title: Clutch actuator
    quantity: pressure / displacement
    series:
      - {ref: "HSV_ClutchFeedback.Clutch_Pressure|node:powertrain.clutch_pressure_bar", label: clutch pressure}
      - {ref: "HSV_ClutchFeedback.Clutch_PistonPosition|node:powertrain.piston_position_mm", label: piston displacement}
  - title: Vehicle jerk
    quantity: jerk
    series:
      - {ref: "node:powertrain.jerk_mps3", label: vehicle jerk}
  - title: Start sequence
    quantity: state
    series:
      - {ref: VCU_Status.VCU_StartPhase, label: VCU start phase, step: true, optional: true}
      - {ref: ECM_Engine.Eng_State, label: engine state, step: true, optional: true}
