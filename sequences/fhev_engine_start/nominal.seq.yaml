# The coordinated engine start of seed 000 (Fig. 11), in the rig's nominal scenario (driver torque
# 60 Nm, 2nd gear, EngineStart requested at 6 s by the driver profile of the config).
# Limits from the paper: transition (request to engine drive) 1.26 s ± 15 %, peak jerk <= 7.5 m/s^3
# + 10 %, ignition at 800 r/min (the first cycle with ignition on: 800 r/min plus one VCU step of the
# cranking speed rise, <= 900 r/min). Measured online at the loop period (1 ms), not from the log.
name: fhev engine start
rig: ../../configs/fhev_engine_start.yaml
tags: [fhev, engine_start]
preconditions:
  - {condition: "VCU_Status.$valid == 1 and ISG_Feedback.$valid == 1 and ECM_Engine.$valid == 1", timeout_s: 1}
constraints:
  - {name: no E2E errors, condition: "stats.e2e_errors == 0"}
  - {name: no timeouts, condition: "stats.timeouts == 0"}
steps:
  - wait_until: {condition: "vcu.start_phase == 2", timeout_s: 7}
  - measure:
      over_s: 1.6
      measurements:
        - {name: transition time, kind: time_between, unit: s, equals: 1.26, tolerance: 0.189,
           a: "vcu.start_phase >= 2", b: "vcu.start_phase == 6"}
        - {name: peak jerk, kind: max, unit: m/s^3, high: 8.25, value: "abs(powertrain.jerk_mps3)"}
        - {name: engine speed at ignition, kind: min, unit: r/min, low: 800, high: 900,
           value: "powertrain.engine_speed_rpm * vcu.ignition + 10000 * (1 - vcu.ignition)"}
  - measure: {name: engine drive, kind: value_at, equals: 1, value: 'VCU_Status.VCU_DriveMode == "EngineDrive"'}
