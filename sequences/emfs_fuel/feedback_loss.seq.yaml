# EMFS_Fuel lost for 1 s: the DECU reports its flow-feedback-lost fault (code 5) within the RX
# timeout (30 ms) + a DECU step (10 ms) + DECU_Status's cycle (100 ms) + 1 ms, stays in Run (this
# config has no safe state for the fuel loop: it goes open loop on the feed-forward), and clears the
# fault once the flow is back.
name: emfs_fuel feedback loss
rig: ../../configs/emfs_fuel.yaml
tags: [emfs, fuel, fault]
preconditions:
  - {condition: "EMFS_Fuel.$valid == 1 and DECU_Status.DECU_Mode == 1", timeout_s: 2}
constraints:
  - {name: no E2E errors, condition: "stats.e2e_errors == 0"}
  - {name: no timeouts, condition: "stats.timeouts == 0"}
steps:
  - set: {target: RIG_Operator.PowerLeverAngle, value: 60}
  - wait: 3
  - suspend:
      constraints: [no E2E errors, no timeouts]
      steps:
        - fault: {kind: drop, message: EMFS_Fuel, duration_s: 1.0}
        - measure: {name: fault reported after, kind: time_between, over_s: 0.3, unit: s, high: 0.141,
                    a: "1", b: "DECU_Status.DECU_FaultCode == 5"}
        - hold: {condition: "DECU_Status.DECU_Mode == 1 and DECU_Status.DECU_FaultCode == 5", duration_s: 0.6}
        - wait_until: {condition: "DECU_Status.DECU_FaultCode == 0", timeout_s: 0.5}
  - hold: {condition: "DECU_Status.DECU_FaultCode == 0 and EMFS_Fuel.$valid == 1", duration_s: 1}
