# expect: "low" less than or equal to "high"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - measure: {name: m, kind: value_at, low: 5, high: 1, value: EMFS_Fuel.FuelFlow}
