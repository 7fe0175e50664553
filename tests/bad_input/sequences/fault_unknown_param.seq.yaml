# expect: has no parameter "speed"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - fault: {kind: drop, message: EMFS_Fuel, speed: 2}
