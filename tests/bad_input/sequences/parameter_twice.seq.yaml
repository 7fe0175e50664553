# expect: value 30 twice
rig: ../../../configs/emfs_fuel.yaml
parameters: {pla_deg: [30, 60, 30]}
steps:
  - wait: 1
