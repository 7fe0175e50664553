# expect: unknown signal "EMFS_Fuel.Nope"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait_until: {condition: "EMFS_Fuel.Nope > 1", timeout_s: 1}
