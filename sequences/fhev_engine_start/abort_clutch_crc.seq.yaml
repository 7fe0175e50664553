# HSV_ClutchFeedback with a corrupted E2E CRC for 100 ms during the clutch fill: the VCU aborts
# the start with E2E_Error (its 15 ms E2E debounce), opens the clutch and drives on electrically.
name: fhev start abort on clutch feedback CRC errors
rig: ../../configs/fhev_engine_start.yaml
tags: [fhev, engine_start, abort]
preconditions:
  - {condition: "VCU_Status.$valid == 1 and HSV_ClutchFeedback.$valid == 1", timeout_s: 1}
steps:
  - wait_until: {condition: 'VCU_Status.VCU_StartPhase == "Ph2_ClutchFill"', timeout_s: 7}
  - wait: 0.2
  - fault: {kind: corrupt_crc, message: HSV_ClutchFeedback, duration_s: 0.1}
  - wait_until: {condition: 'VCU_Status.VCU_AbortReason == "E2E_Error"', timeout_s: 0.1}
  - measure: {name: electric drive, kind: value_at, equals: 1, value: 'VCU_Status.VCU_DriveMode == "ElectricDrive"'}
  - wait: 0.5
  - measure: {name: clutch pressure released, kind: value_at, unit: bar, high: 0.5, value: powertrain.clutch_pressure_bar}
  - measure: {name: ISG drives on, kind: value_at, unit: Nm, low: 56, high: 64, value: powertrain.isg_torque_nm}
