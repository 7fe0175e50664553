# FHEV engine-start rig (seed 000): the plant side. The rig simulates the engine with its ECU,
# the ISG with its inverter, the HSV driver and the clutch hydraulics, the wet clutch, the DCT and
# the vehicle, and the driver; the VCU is outside: a real ECU on the bus, another process, or the
# scripted stand-in role below.
#
#   rig run configs/fhev_plant.yaml --role plant --clock wall --bus socketcan:vcan0   # real VCU
#   rig run configs/fhev_plant.yaml                                                   # with the scripted VCU
name: fhev_plant
description: FHEV powertrain plant (engine, ISG, PWM HSV + clutch hydraulics, driveline) over dbc/fhev_powertrain.dbc
dbc: [../dbc/fhev_powertrain.dbc]
bus: local:fhev
clock: virtual
period_us: 1000
duration_s: 10
log:
  path: runs/{name}-{roles}-{stamp}.mcap
  nodes_every_ms: 10

roles:
  plant:
    nodes: [powertrain, driver]
  vcu_script:                 # an open-loop bench script standing in for the VCU (issue 4 brings the real one)
    nodes: [vcu_script]

nodes:
  powertrain:
    model: fhev.powertrain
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
    period_us: 10000          # RIG_Driver goes out every 10 ms
    params:
      outputs:
        mode: {unit: "-", interpolate: step, points: [[0, 1], [6, 2]]}        # ElectricDrive, EngineStart at 6 s
        torque_nm: {unit: Nm, points: [[0, 0], [0.5, 60], [10, 60]]}
        gear: {unit: "-", interpolate: step, points: [[0, 1]]}
    outputs:
      mode: RIG_Driver.Drv_ModeRequest
      torque_nm: RIG_Driver.Drv_TorqueRequest
      gear: RIG_Vehicle.DCT_Gear
  vcu_script:
    model: profile
    params:
      outputs:
        isg_mode: {unit: "-", interpolate: step, points: [[0, 1]]}
        isg_torque_nm: {unit: Nm, points: [[0, 0], [0.5, 60], [6, 60], [6.2, 95], [7.5, 95], [8.5, 20]]}
        hsv_enable: {unit: "-", interpolate: step, points: [[0, 0], [6, 1]]}
        hsv_duty_pct: {unit: "%", points: [[0, 0], [6, 0], [6.05, 35], [7.2, 45], [7.6, 100]]}
        throttle_deg: {unit: deg, points: [[0, 0], [6.9, 0], [7.0, 10], [10, 10]]}
        ignition: {unit: "-", interpolate: step, points: [[0, 0], [6.9, 1]]}
        fuel: {unit: "-", interpolate: step, points: [[0, 0], [6.9, 1]]}
    outputs:
      isg_mode: VCU_ISGCmd.ISG_ModeRequest
      isg_torque_nm: VCU_ISGCmd.ISG_TorqueRequest
      hsv_enable: VCU_HSVCmd.HSV_Enable
      hsv_duty_pct: VCU_HSVCmd.HSV_DutyRequest
      throttle_deg: VCU_EngineCmd.Eng_ThrottleRequest
      ignition: VCU_EngineCmd.Eng_IgnitionEnable
      fuel: VCU_EngineCmd.Eng_FuelEnable
