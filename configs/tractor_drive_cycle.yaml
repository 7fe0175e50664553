# Parallel-hybrid John Deere 9370R tractor (seed 004, Dere 2017), the third simulation of section 4:
# "the standard drive cycle is taken as an input velocity signal" (the thesis does not name it). Here:
# the ECE R15 elementary urban cycle (195 s: accelerations, cruises, braking and idles), its 50 km/h
# segment limited to the tractor's 40 km/h road speed, driven at 44,000 lb from a low SOC (33 %), with
# the brake pedal in the decelerations and the park switch in the two long idles (ParkCharge): a
# road-transport duty with all of the VCU's modes (Start, Accelerate, Cruise, Brake, ParkCharge), charge
# sustaining (SOC above 30 %). Vehicle-speed PI Ki 0.4 as configs/tractor_grade.yaml (why: there).
#
#   rig run configs/tractor_drive_cycle.yaml
name: tractor_drive_cycle
description: John Deere 9370R HEV (seed 004) at 44,000 lb on the ECE R15 cycle (40 km/h top), SOC 33 %
dbc: [../dbc/tractor_hev.dbc]
bus: local:tractor_drive_cycle
clock: virtual
period_us: 10000              # every frame of dbc/tractor_hev.dbc is 10 ms (the thesis' Ts = 0.01 s)
duration_s: 195
log:
  path: runs/{name}-{roles}-{stamp}.mcap
  nodes_every_ms: 10

roles:
  plant:                      # the rig: ECM, MGU, BMS, TCU and the vehicle, the driver and the road
    nodes: [powertrain, driver, road]
  vcu:                        # the ECU under test; replace by the real VCU on a real bus
    nodes: [vcu]

nodes:
  powertrain:
    model: tractor.powertrain
    params:
      vehicle.mass_kg: 19958  # 44,000 lb, the tractor of section 4's grade simulation
      battery.initial_soc_pct: 33   # low: charge-sustaining from just above the 30 % of sec. 3.1.1
    inputs:
      ice_enable: VCU_ICECmd.ICE_Enable
      ice_throttle_pct: VCU_ICECmd.ICE_ThrottleDemand
      mg_mode: VCU_MGCmd.MG_ModeRequest
      mg_motor_torque_nm: VCU_MGCmd.MG_MotorTorqueDemand
      mg_gen_torque_nm: VCU_MGCmd.MG_GenTorqueDemand
      tc_lockup: VCU_DrivelineCmd.TC_LockupRequest
      motor_clutch: VCU_DrivelineCmd.MotorClutch_Request
      synchro_position: VCU_DrivelineCmd.Synchro_PositionRequest
      gear_selector: VCU_DrivelineCmd.Trans_GearRequest
      brake_pct: VCU_BrakeCmd.Brake_Demand
      grade_deg: RIG_TractorVehicle.Veh_RoadGrade
    outputs:
      ice_speed_rpm: ECM_ICEFeedback.ICE_Speed
      ice_torque_nm: ECM_ICEFeedback.ICE_Torque
      mg_state: MGU_Feedback.MG_State
      mg_speed_rpm: MGU_Feedback.MG_Speed
      mg_torque_nm: MGU_Feedback.MG_Torque
      mg_torque_available_nm: MGU_Feedback.MG_TorqueAvailable
      soc_pct: BMS_Battery.Batt_SOC
      battery_voltage_v: BMS_Battery.Batt_Voltage
      battery_current_a: BMS_Battery.Batt_Current
      tc_speed_ratio: TCU_Feedback.TC_SpeedRatio
      gear: TCU_Feedback.Trans_Gear
      ground_speed_kmh: RIG_TractorVehicle.Veh_GroundSpeed
      drawbar_force_kn: RIG_TractorVehicle.Veh_DrawbarForce
  driver:
    model: profile
    params:
      outputs:
        # ECE R15 (UN ECE R83 elementary urban cycle, 195 s): idle, 0-15, 15, 15-0, idle, 0-32, 32, 32-0,
        # idle, 0-50, 50, 50-35, 35, 35-0, idle km/h; the 50 km/h segment limited to 40 km/h (the 9370R's
        # road speed); accelerations and decelerations at the cycle's times
        speed_kmh:
          unit: km/h
          points: [[0, 0], [11, 0], [15, 15], [23, 15], [28, 0], [49, 0], [61, 32], [85, 32], [96, 0],
                   [117, 0], [138, 40], [155, 40], [163, 35], [176, 35], [188, 0], [195, 0]]
        # the driver brakes in the decelerations to standstill (chosen travel: ~0.8 m/s^2 at 44,000 lb of
        # the 100 kN service brakes, plant_models/tractor/vehicle.yaml) and holds the tractor until the
        # next acceleration (the park switch's ParkCharge brakes at 30 % by itself); 40 -> 35 km/h coasts
        brake_pct:
          unit: "%"
          interpolate: step
          points: [[0, 10], [11, 0], [23, 16], [28, 10], [31, 0], [46, 10], [49, 0], [85, 16], [96, 10],
                   [99, 0], [114, 10], [117, 0], [176, 16], [188, 10]]
        # parked (ParkCharge) in the two long idles: the tractor stands at 30 s and at 98 s
        park: {unit: "-", interpolate: step, points: [[0, 0], [31, 1], [46, 0], [99, 1], [114, 0]]}
    outputs:
      speed_kmh: RIG_TractorDriver.Drv_SpeedDemand
      brake_pct: RIG_TractorDriver.Drv_BrakePedal
      park: RIG_TractorDriver.Drv_ParkSwitch
  road:
    model: profile
    params:
      outputs:
        grade_deg: {unit: deg, points: [[0, 0]]}
    outputs:
      grade_deg: RIG_TractorVehicle.Veh_RoadGrade
  vcu:
    model: tractor.vcu
    params:
      speed_ki: 0.4           # seed 004 sec. 4 parameter list: "Control Vehicle Speed ... Ki = 0.4" (header)
    inputs:
      speed_demand_kmh: RIG_TractorDriver.Drv_SpeedDemand
      brake_pedal_pct: RIG_TractorDriver.Drv_BrakePedal
      park_switch: RIG_TractorDriver.Drv_ParkSwitch
      driver_valid: RIG_TractorDriver.$valid
      driver_timeout: RIG_TractorDriver.$timeout
      ground_speed_kmh: RIG_TractorVehicle.Veh_GroundSpeed
      grade_deg: RIG_TractorVehicle.Veh_RoadGrade
      vehicle_valid: RIG_TractorVehicle.$valid
      vehicle_timeout: RIG_TractorVehicle.$timeout
      ice_speed_rpm: ECM_ICEFeedback.ICE_Speed
      ice_torque_nm: ECM_ICEFeedback.ICE_Torque
      ice_valid: ECM_ICEFeedback.$valid
      ice_timeout: ECM_ICEFeedback.$timeout
      mg_state: MGU_Feedback.MG_State
      mg_speed_rpm: MGU_Feedback.MG_Speed
      mg_torque_nm: MGU_Feedback.MG_Torque
      mg_torque_available_nm: MGU_Feedback.MG_TorqueAvailable
      mg_valid: MGU_Feedback.$valid
      mg_timeout: MGU_Feedback.$timeout
      soc_pct: BMS_Battery.Batt_SOC
      battery_voltage_v: BMS_Battery.Batt_Voltage
      battery_current_a: BMS_Battery.Batt_Current
      bms_valid: BMS_Battery.$valid
      bms_timeout: BMS_Battery.$timeout
      tc_speed_ratio: TCU_Feedback.TC_SpeedRatio
      gear: TCU_Feedback.Trans_Gear
      tcu_valid: TCU_Feedback.$valid
      tcu_timeout: TCU_Feedback.$timeout
    outputs:
      ice_enable: VCU_ICECmd.ICE_Enable
      ice_speed_demand_rpm: VCU_ICECmd.ICE_SpeedDemand
      ice_throttle_pct: VCU_ICECmd.ICE_ThrottleDemand
      mg_mode: VCU_MGCmd.MG_ModeRequest
      mg_motor_torque_nm: VCU_MGCmd.MG_MotorTorqueDemand
      mg_gen_torque_nm: VCU_MGCmd.MG_GenTorqueDemand
      tc_lockup: VCU_DrivelineCmd.TC_LockupRequest
      motor_clutch: VCU_DrivelineCmd.MotorClutch_Request
      synchro_position: VCU_DrivelineCmd.Synchro_PositionRequest
      gear_request: VCU_DrivelineCmd.Trans_GearRequest
      brake_pct: VCU_BrakeCmd.Brake_Demand
      mode: VCU_TractorStatus.VCU_OperatingMode
      safe_state_reason: VCU_TractorStatus.VCU_SafeStateReason
      speed_buffer_mean_kmh: VCU_TractorStatus.VCU_SpeedBufferMean
