# expect: unknown key "finall"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - measure: {name: m, kind: rise_time, over_s: 1, initial: 0, finall: 1, value: EMFS_Fuel.FuelFlow}
