# expect: too many parts
rig: ../../../configs/emfs_fuel.yaml
steps:
  - hold: {condition: "EMFS_Fuel.FuelFlow.real > 1", duration_s: 1}
