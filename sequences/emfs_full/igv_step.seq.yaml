# A 20 % stroke IGV step (PLA 10 -> 34 deg: 10 -> 22 mm of its 60 mm stroke): overshoot <= 5 %,
# 2 % settling <= 1 s (the demand is rate-limited to 40 mm/s: 0.3 s for the step; loop time
# constant ~0.1 s over CAN at 10 ms). Measured 0.87 %, 0.51 s.
name: emfs_full IGV 20 % step
rig: ../../configs/emfs_full.yaml
tags: [emfs, servo]
constraints:
  - {name: no DECU fault, condition: "DECU_Status.DECU_FaultCode == 0"}
steps:
  - set: {target: RIG_Operator.PowerLeverAngle, value: 10}
  - wait: 5
  - set: {target: RIG_Operator.PowerLeverAngle, value: 34}
  - measure:
      over_s: 2
      measurements:
        - {name: overshoot, kind: overshoot, high: 5, initial: 10, final: 22, value: emfs.igv_true_mm}
        - {name: settling time, kind: settling_time, high: 1.0, initial: 10, final: 22, value: emfs.igv_true_mm}
