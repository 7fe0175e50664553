# The engine start over a grid of driver torque requests. Every point must complete the start
# (engine drive, no abort) with ignition at 800 r/min; the transition time and peak jerk are
# recorded (the paper's limits are for its scenario, checked in nominal.seq.yaml).
name: fhev engine start torque grid
rig: ../../configs/fhev_engine_start.yaml
tags: [fhev, engine_start, grid]
parameters:
  torque_nm: [40, 60, 80]
preconditions:
  - {condition: "VCU_Status.$valid == 1 and VCU_HSVCmd.$valid == 1 and VCU_ISGCmd.$valid == 1 and VCU_EngineCmd.$valid == 1 and ISG_Feedback.$valid == 1 and ECM_Engine.$valid == 1", timeout_s: 1}
constraints:
  - {name: no E2E errors, condition: "stats.e2e_errors == 0"}
  - {name: no timeouts, condition: "stats.timeouts == 0"}
  - {name: no abort, condition: 'VCU_Status.VCU_AbortReason == "None"'}
steps:
  - set: {target: RIG_Driver.Drv_TorqueRequest, value: "{torque_nm}"}
  - wait_until: {condition: 'VCU_Status.VCU_StartPhase == "Ph2_ClutchFill"', timeout_s: 7}
  - measure:
      over_s: 2.0
      measurements:
        - {name: transition time, kind: time_between, unit: s, a: "VCU_Status.VCU_StartPhase >= 2", b: 'VCU_Status.VCU_StartPhase == "Ph6_EngineDrive"'}
        - {name: peak jerk, kind: max, unit: m/s^3, value: "abs(powertrain.jerk_mps3)"}
        - {name: engine speed at ignition, kind: min, unit: r/min, low: 800, high: 900,
           value: "ECM_Engine.Eng_Speed * VCU_EngineCmd.Eng_IgnitionEnable + 10000 * (1 - VCU_EngineCmd.Eng_IgnitionEnable)"}
  - measure: {name: engine drive, kind: value_at, equals: 1, value: 'VCU_Status.VCU_DriveMode == "EngineDrive"'}
