# Parallel-hybrid John Deere 9370R tractor (seed 004, Dere 2017) at 44,000 lb (section 4, "Effect of
# the road grade angle on the vehicle speed", fig. 4.6): the driver asks 25 km/h; once the tractor
# cruises the road grade rises from 0 to 10 % (5.71 deg) between 30 and 35 s. The 20 % case (11.31 deg)
# and 60,000 lb (27216 kg) are the same config with the grade / mass changed:
# tests/test_tractor_closed_loop.py and sequences/tractor/grade.seq.yaml.
#
# The vehicle-speed PI's Ki: 0.4 here (the thesis' parameter list, sec. 4), not the 0.008 that the
# step response's figures are noted at (configs/tractor.yaml): with 0.008 the integral time Kp/Ki is
# 275 s and the tractor cruises on its P offset, 23.7 km/h at 44,000 lb on the flat (5 % low), where
# the thesis holds 25 km/h (chosen, marked).
#
#   rig run configs/tractor_grade.yaml
name: tractor_grade
description: John Deere 9370R parallel HEV (seed 004) at 44,000 lb, 25 km/h up a 10 % grade (fig. 4.6)
dbc: [../dbc/tractor_hev.dbc]
bus: local:tractor_grade
clock: virtual
period_us: 10000              # every frame of dbc/tractor_hev.dbc is 10 ms (the thesis' Ts = 0.01 s)
duration_s: 60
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
      vehicle.mass_kg: 19958  # 44,000 lb: the grade simulation (section 4, fig. 4.6)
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
        speed_kmh: {unit: km/h, interpolate: step, points: [[0, 25]]}
        brake_pct: {unit: "%", points: [[0, 0]]}
        park: {unit: "-", interpolate: step, points: [[0, 0]]}
    outputs:
      speed_kmh: RIG_TractorDriver.Drv_SpeedDemand
      brake_pct: RIG_TractorDriver.Drv_BrakePedal
      park: RIG_TractorDriver.Drv_ParkSwitch
  road:
    model: profile
    params:
      outputs:
        grade_deg: {unit: deg, points: [[0, 0], [30, 0], [35, 5.71]]}   # 10 % (atan 0.1) from 30 to 35 s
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
