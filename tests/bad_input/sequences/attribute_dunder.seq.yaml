# expect: names starting with "__"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait_until: {condition: "EMFS_Fuel.FuelFlow.__class__ == 1", timeout_s: 1}
