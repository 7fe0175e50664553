# Plot layout of the parallel-hybrid tractor (seed 004, section 4 figs 4.1-4.5: vehicle speed vs
# demand, engine and motor torque, engine and motor speed, SOC, torque to the final drive), drawn by
# `rig plot LOG` for runs of tractor.yaml and of the configs listed below.
# Schema: rig/plot.py (panels of title, quantity, series of ref "M.S|node:n.port", label, step, optional).
configs: [tractor_grade.yaml, tractor_drive_cycle.yaml]
panels:
  - title: Vehicle speed (fig. 4.1)
    quantity: speed
    series:
      - {ref: "RIG_TractorDriver.Drv_SpeedDemand|node:driver.speed_kmh", label: demand}
      - {ref: "RIG_TractorVehicle.Veh_GroundSpeed|node:powertrain.ground_speed_kmh", label: vehicle}
      - {ref: "VCU_TractorStatus.VCU_SpeedBufferMean|node:vcu.speed_buffer_mean_kmh", label: speed buffer mean (VCU), optional: true}
  - title: Engine and motor torque (fig. 4.2)
    quantity: torque
    series:
      - {ref: "ECM_ICEFeedback.ICE_Torque|node:powertrain.ice_torque_nm", label: engine}
      - {ref: "MGU_Feedback.MG_Torque|node:powertrain.mg_torque_nm", label: motor/generator}
      - {ref: "VCU_MGCmd.MG_MotorTorqueDemand|node:vcu.mg_motor_torque_nm", label: motor demand}
      - {ref: "VCU_MGCmd.MG_GenTorqueDemand|node:vcu.mg_gen_torque_nm", label: generator demand}
  - title: Engine and motor speed (fig. 4.3)
    quantity: speed
    series:
      - {ref: "ECM_ICEFeedback.ICE_Speed|node:powertrain.ice_speed_rpm", label: engine}
      - {ref: "VCU_ICECmd.ICE_SpeedDemand|node:vcu.ice_speed_demand_rpm", label: engine demand}
      - {ref: "MGU_Feedback.MG_Speed|node:powertrain.mg_speed_rpm", label: motor/generator}
  - title: Battery state of charge (fig. 4.4)
    quantity: state of charge
    series:
      - {ref: "BMS_Battery.Batt_SOC|node:powertrain.soc_pct", label: SOC}
  - title: Torque to the final drive (fig. 4.5) and drawbar pull
    quantity: torque
    series:
      - {ref: "node:powertrain.wheel_torque_nm", label: axle torque, optional: true}
  - title: Modes and gear
    quantity: state
    series:
      - {ref: VCU_TractorStatus.VCU_OperatingMode, label: VCU mode, step: true}
      - {ref: TCU_Feedback.Trans_Gear, label: gear, step: true}
      - {ref: MGU_Feedback.MG_State, label: M/G state, step: true}
