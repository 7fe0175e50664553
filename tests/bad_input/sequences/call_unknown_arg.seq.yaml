# expect: has no parameter "speed"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - call: {sequence: helper/level.sub.yaml, args: {speed: 1}}
