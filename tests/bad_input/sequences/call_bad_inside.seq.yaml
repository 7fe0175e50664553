# expect: unknown signal "EMFS_Fuel.Nope"
# names: helper/bad_signal.sub.yaml
rig: ../../../configs/emfs_fuel.yaml
steps:
  - call: {sequence: helper/bad_signal.sub.yaml}
