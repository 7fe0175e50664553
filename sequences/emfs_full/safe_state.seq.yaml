# EMFS_Actuators dropped, CRC-corrupted or frozen (its E2E counter): the DECU enters its safe state
# within the RX timeout (30 ms) + a DECU step (10 ms) + DECU_Status's cycle (100 ms) + 1 ms, with a
# fault code, and 4 s later both actuators are retracted (< 0.5 mm).
name: emfs_full safe state
rig: ../../configs/emfs_full.yaml
tags: [emfs, safe_state, fault]
parameters:
  fault: [drop, corrupt_crc, counter_freeze]
steps:
  - set: {target: RIG_Operator.PowerLeverAngle, value: 60}
  - wait: 4
  - fault: {kind: "{fault}", message: EMFS_Actuators}
  - measure: {name: safe state after, kind: time_between, over_s: 0.3, unit: s, high: 0.141,
              a: "1", b: "DECU_Status.DECU_Mode == 2"}
  - measure: {name: fault code set, kind: value_at, low: 1, value: DECU_Status.DECU_FaultCode}
  - wait: 4
  - measure: {name: retracted, kind: max, over_s: 0.1, unit: mm, high: 0.5, value: "max(emfs.igv_true_mm, emfs.pts_true_mm)"}
