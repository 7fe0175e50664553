# expect: YAML error
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait: [1
