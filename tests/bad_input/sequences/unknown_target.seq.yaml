# expect: "Nope_Msg.X" is no node input
rig: ../../../configs/emfs_fuel.yaml
steps:
  - set: {target: Nope_Msg.X, value: 1}
