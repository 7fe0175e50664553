# expect: greater than or equal to 0, but got -1
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait: -1
