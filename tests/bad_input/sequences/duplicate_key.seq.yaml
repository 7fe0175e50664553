# expect: duplicate key "timeout_s"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait_until:
      condition: "EMFS_Fuel.$valid == 1"
      timeout_s: 1
      timeout_s: 2
