rig: ../../../../configs/emfs_fuel.yaml
steps:
  - hold: {condition: "EMFS_Fuel.Nope < 1", duration_s: 1}
