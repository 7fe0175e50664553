# expect: needs its parameter "level"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - call: {sequence: helper/level.sub.yaml}
