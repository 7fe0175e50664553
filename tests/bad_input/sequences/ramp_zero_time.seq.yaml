# expect: greater than 0, but got 0
rig: ../../../configs/emfs_fuel.yaml
steps:
  - ramp: {target: decu.pla_deg, to: 30, over_s: 0}
