# expect: names starting with "__"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait_until: {condition: "__import__('os')", timeout_s: 1}
