# expect: unknown key "stepz"
rig: ../../../configs/emfs_fuel.yaml
stepz:
  - wait: 1
