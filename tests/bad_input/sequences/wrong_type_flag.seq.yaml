# expect: continue_on_fail: expected true or false
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait: 1
    continue_on_fail: 1
