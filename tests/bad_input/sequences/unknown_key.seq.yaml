# expect: unknown key "timeout"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait_until: {condition: "EMFS_Fuel.$valid == 1", timeout: 1}
