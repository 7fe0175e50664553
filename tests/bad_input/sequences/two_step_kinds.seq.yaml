# expect: a step has one kind
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait: 1
    log: two
