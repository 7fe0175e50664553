# expect: unknown kind "median"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - measure: {name: m, kind: median, value: EMFS_Fuel.FuelFlow}
