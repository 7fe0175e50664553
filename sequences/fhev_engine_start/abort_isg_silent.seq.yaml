# ISG_Feedback silent for 100 ms during the clutch fill: the VCU aborts the start with
# SignalTimeout (the rig's RX timeout, 3 cycles), opens the clutch and drives on electrically.
name: fhev start abort on ISG feedback silence
rig: ../../configs/fhev_engine_start.yaml
tags: [fhev, engine_start, abort]
preconditions:
  - {condition: "VCU_Status.$valid == 1 and ISG_Feedback.$valid == 1", timeout_s: 1}
steps:
  - wait_until: {condition: 'VCU_Status.VCU_StartPhase == "Ph2_ClutchFill"', timeout_s: 7}
  - wait: 0.2
  - fault: {kind: silent, message: ISG_Feedback, duration_s: 0.1}
  - wait_until: {condition: 'VCU_Status.VCU_AbortReason == "SignalTimeout"', timeout_s: 0.1}
  - measure: {name: electric drive, kind: value_at, equals: 1, value: 'VCU_Status.VCU_DriveMode == "ElectricDrive"'}
  - wait: 0.5
  - measure: {name: clutch pressure released, kind: value_at, unit: bar, high: 0.5, value: powertrain.clutch_pressure_bar}
