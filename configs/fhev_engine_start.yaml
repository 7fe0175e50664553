# FHEV engine start while driving (seed 000 sections 5.2 and 6, Fig 11), closed loop over CAN:
# the plant (powertrain + driver, as in configs/fhev_plant.yaml) against the VCU's coordinated
# six-phase start (controllers/vcu/engine_start.py). Electric driving at a constant 60 Nm in 2nd
# gear, the driver asks for the engine at 6 s; the transition is over by ~7.3 s.
#
#   rig run configs/fhev_engine_start.yaml                       both roles in one process, virtual time
#   rig run configs/fhev_engine_start.yaml --clock wall          the same in real time
#   rig run configs/fhev_engine_start.yaml --role plant --clock wall --bus socketcan:vcan0
#   rig run configs/fhev_engine_start.yaml --role vcu   --clock wall --bus socketcan:vcan0   # the VCU as a virtual ECU process
name: fhev_engine_start
description: FHEV engine start while driving (seed 000 Fig 11) - plant + driver against the coordinated-start VCU
dbc: [../dbc/fhev_powertrain.dbc]
bus: local:fhev_start
clock: virtual
period_us: 1000
duration_s: 10
log:
  path: runs/{name}-{roles}-{stamp}.mcap
  nodes_every_ms: 10

roles:
  plant:                      # the rig: engine + ECM, ISG + inverter, HSV driver + clutch, DCT + vehicle, driver
    nodes: [powertrain, driver]
  vcu:                        # the ECU under test; replace by the real VCU on a real bus
    nodes: [vcu]

nodes:
  powertrain:
    model: fhev.powertrain
    params:
      # The HSV flow as the paper's eq 9 prints it (duty-averaged orifice areas, through the PWM
      # latency lag), as in its simulation (Fig 11). The switched 50 Hz PWM valve (the plant's
      # default) makes the slipping clutch's torque ripple by +-40..60 Nm at 50 Hz, which alone
      # gives +-8..11 m/s^3 of vehicle jerk that no ISG compensation at a 10 ms CAN cycle can
      # cancel (tests/test_vcu_engine_start.py runs that case too).
      hydraulics.hsv.mode: averaged
    inputs:
      isg_torque_request_nm: VCU_ISGCmd.ISG_TorqueRequest
      isg_mode: VCU_ISGCmd.ISG_ModeRequest
      hsv_duty_pct: VCU_HSVCmd.HSV_DutyRequest
      hsv_enable: VCU_HSVCmd.HSV_Enable
      reversing_valve: VCU_HSVCmd.RevValve_Enable
      throttle_deg: VCU_EngineCmd.Eng_ThrottleRequest
      ignition_enable: VCU_EngineCmd.Eng_IgnitionEnable
      fuel_enable: VCU_EngineCmd.Eng_FuelEnable
      gear: RIG_Vehicle.DCT_Gear            # the TCU is the driver script below
    outputs:
      isg_torque_nm: ISG_Feedback.ISG_TorqueActual
      isg_speed_rpm: ISG_Feedback.ISG_SpeedActual
      isg_torque_available_nm: ISG_Feedback.ISG_TorqueAvailable
      isg_state: ISG_Feedback.ISG_State
      clutch_pressure_bar: HSV_ClutchFeedback.Clutch_Pressure
      piston_position_mm: HSV_ClutchFeedback.Clutch_PistonPosition
      supply_pressure_bar: HSV_ClutchFeedback.Clutch_SupplyPressure
      engine_state: ECM_Engine.Eng_State
      engine_speed_rpm: ECM_Engine.Eng_Speed
      engine_torque_nm: ECM_Engine.Eng_Torque
      throttle_deg: ECM_Engine.Eng_ThrottleAngle
      map_kpa: ECM_Intake.Eng_ManifoldPressure
      fuel_flow_gps: ECM_Intake.Eng_FuelFlow
      air_flow_gps: ECM_Intake.Eng_AirMassFlow
      vehicle_speed_kmh: RIG_Vehicle.Veh_Speed
      wheel_speed_rpm: RIG_Vehicle.Veh_WheelSpeed
  driver:
    model: profile
    params:
      outputs:
        mode: {unit: "-", interpolate: step, points: [[0, 1], [6, 2]]}        # ElectricDrive, EngineStart at 6 s
        torque_nm: {unit: Nm, points: [[0, 0], [0.5, 60], [10, 60]]}
        # 2nd gear: at the request the ISG turns ~1400 r/min (18.5 km/h), a speed the engine
        # reaches right after firing (in 1st gear it would be ~3700 r/min)
        gear: {unit: "-", interpolate: step, points: [[0, 2]]}
    outputs:
      mode: RIG_Driver.Drv_ModeRequest
      torque_nm: RIG_Driver.Drv_TorqueRequest
      gear: RIG_Vehicle.DCT_Gear
  vcu:
    model: vcu.engine_start
    period_us: 5000                       # the HSV command and the clutch feedback run at 5 ms
    inputs:
      mode_request: RIG_Driver.Drv_ModeRequest
      torque_request_nm: RIG_Driver.Drv_TorqueRequest
      driver_valid: RIG_Driver.$valid
      driver_timeout: RIG_Driver.$timeout
      isg_speed_rpm: ISG_Feedback.ISG_SpeedActual
      isg_torque_available_nm: ISG_Feedback.ISG_TorqueAvailable
      isg_state: ISG_Feedback.ISG_State
      isg_counter: ISG_Feedback.ISG_Feedback_Counter
      isg_valid: ISG_Feedback.$valid
      isg_timeout: ISG_Feedback.$timeout
      engine_speed_rpm: ECM_Engine.Eng_Speed
      engine_torque_nm: ECM_Engine.Eng_Torque
      engine_state: ECM_Engine.Eng_State
      engine_counter: ECM_Engine.ECM_Engine_Counter
      engine_valid: ECM_Engine.$valid
      engine_timeout: ECM_Engine.$timeout
      clutch_pressure_bar: HSV_ClutchFeedback.Clutch_Pressure
      piston_position_mm: HSV_ClutchFeedback.Clutch_PistonPosition
      supply_pressure_bar: HSV_ClutchFeedback.Clutch_SupplyPressure
      clutch_counter: HSV_ClutchFeedback.HSV_ClutchFeedback_Counter
      clutch_valid: HSV_ClutchFeedback.$valid
      clutch_timeout: HSV_ClutchFeedback.$timeout
    outputs:
      isg_mode: VCU_ISGCmd.ISG_ModeRequest
      isg_torque_nm: VCU_ISGCmd.ISG_TorqueRequest
      hsv_duty_pct: VCU_HSVCmd.HSV_DutyRequest
      hsv_enable: VCU_HSVCmd.HSV_Enable
      reversing_valve: VCU_HSVCmd.RevValve_Enable
      throttle_deg: VCU_EngineCmd.Eng_ThrottleRequest
      ignition: VCU_EngineCmd.Eng_IgnitionEnable
      fuel: VCU_EngineCmd.Eng_FuelEnable
      start_phase: VCU_Status.VCU_StartPhase
      abort_reason: VCU_Status.VCU_AbortReason
      clutch_state: VCU_Status.VCU_ClutchState
      drive_mode: VCU_Status.VCU_DriveMode
      slip_rpm: VCU_Status.VCU_ClutchSlipSpeed
      elapsed_s: VCU_Status.VCU_StartElapsedTime
