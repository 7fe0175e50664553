# expect: bad expression
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait_until: {condition: "EMFS_Fuel.FuelFlow >", timeout_s: 1}
