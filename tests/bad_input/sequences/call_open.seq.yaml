# expect: unknown function "open"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait_until: {condition: "open('f') == 1", timeout_s: 1}
