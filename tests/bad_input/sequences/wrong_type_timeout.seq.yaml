# expect: expected a number, but got 'soon'
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait_until: {condition: "EMFS_Fuel.$valid == 1", timeout_s: soon}
