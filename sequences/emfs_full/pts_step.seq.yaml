# A 20 % stroke PTS step (PLA 10 -> 40 deg: 35 -> 26 mm of its 45 mm stroke): overshoot <= 5 %,
# 2 % settling <= 1 s (demand rate-limited to 30 mm/s). Measured 1.67 %, 0.59 s.
name: emfs_full PTS 20 % step
rig: ../../configs/emfs_full.yaml
tags: [emfs, servo]
constraints:
  - {name: no DECU fault, condition: "DECU_Status.DECU_FaultCode == 0"}
steps:
  - set: {target: RIG_Operator.PowerLeverAngle, value: 10}
  - wait: 5
  - set: {target: RIG_Operator.PowerLeverAngle, value: 40}
  - measure:
      over_s: 2
      measurements:
        - {name: overshoot, kind: overshoot, high: 5, initial: 35, final: 26, value: emfs.pts_true_mm}
        - {name: settling time, kind: settling_time, high: 1.0, initial: 35, final: 26, value: emfs.pts_true_mm}
