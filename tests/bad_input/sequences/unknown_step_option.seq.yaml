# expect: unknown key "continue_on_error"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait: 1
    continue_on_error: true
