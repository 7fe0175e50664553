# expect: runs on rig
rig: ../../../configs/emfs_fuel.yaml
steps:
  - call: {sequence: helper/other_rig.sub.yaml}
