# expect: less than or equal to 2000
rig: ../../../configs/emfs_fuel.yaml
steps:
  - fault: {kind: set, message: EMFS_Fuel, signal: FuelFlow, value: 5000, duration_s: 1}
