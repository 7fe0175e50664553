# The coordinated engine start of seed 000 (Fig. 11), in the rig's nominal scenario (driver torque
# 60 Nm, 2nd gear, EngineStart requested at 6 s by the driver profile of the config).
# Limits from the paper: transition (request to engine drive) 1.26 s ± 15 %, peak jerk <= 7.5 m/s^3
# + 10 %, ignition at 800 r/min (the first cycle with ignition on: 800 r/min plus one VCU step of the
# cranking speed rise, <= 900 r/min). Measured online at the loop period (1 ms) on the bus signals
# (VCU_Status, VCU_EngineCmd, ECM_Engine: 10 ms), so the same file runs against a real VCU.
name: fhev engine start
rig: ../../configs/fhev_engine_start.yaml
tags: [fhev, engine_start]
preconditions:
  - {condition: "VCU_Status.$valid == 1 and VCU_HSVCmd.$valid == 1 and VCU_ISGCmd.$valid == 1 and VCU_EngineCmd.$valid == 1 and ISG_Feedback.$valid == 1 and ECM_Engine.$valid == 1", timeout_s: 1}
constraints:
  - {name: no E2E errors, condition: "stats.e2e_errors == 0"}
  - {name: no timeouts, condition: "stats.timeouts == 0"}
steps:
  - wait_until: {condition: 'VCU_Status.VCU_StartPhase == "Ph2_ClutchFill"', timeout_s: 7}
  - measure:
      over_s: 1.6
      measurements:
        - {name: transition time, kind: time_between, unit: s, equals: 1.26, tolerance: 0.189,
           a: "VCU_Status.VCU_StartPhase >= 2", b: 'VCU_Status.VCU_StartPhase == "Ph6_EngineDrive"'}
        - {name: peak jerk, kind: max, unit: m/s^3, high: 8.25, value: "abs(powertrain.jerk_mps3)"}
        - {name: engine speed at ignition, kind: min, unit: r/min, low: 800, high: 900,
           value: "ECM_Engine.Eng_Speed * VCU_EngineCmd.Eng_IgnitionEnable + 10000 * (1 - VCU_EngineCmd.Eng_IgnitionEnable)"}
  - measure: {name: engine drive, kind: value_at, equals: 1, value: 'VCU_Status.VCU_DriveMode == "EngineDrive"'}
