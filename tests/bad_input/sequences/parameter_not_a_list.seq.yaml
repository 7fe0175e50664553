# expect: parameters.pla_deg: expected a list
rig: ../../../configs/emfs_fuel.yaml
parameters: {pla_deg: 30}
steps:
  - wait: 1
