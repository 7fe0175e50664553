# expect: clear: no fault with id "loss"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - fault: {id: drop1, kind: drop, message: EMFS_Fuel}
  - clear: loss
