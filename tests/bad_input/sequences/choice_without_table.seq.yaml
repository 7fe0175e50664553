# expect: has no value table
rig: ../../../configs/emfs_fuel.yaml
steps:
  - hold: {condition: 'EMFS_Fuel.FuelFlow == "High"', duration_s: 1}
