# expect: unknown parameter "level"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait_until: {condition: "EMFS_Fuel.FuelFlow > {level}", timeout_s: 1}
