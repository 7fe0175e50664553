# expect: only functions can be called
rig: ../../../configs/emfs_fuel.yaml
preconditions:
  - {condition: "EMFS_Fuel.FuelFlow.conjugate() > 1"}
