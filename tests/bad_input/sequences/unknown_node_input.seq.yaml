# expect: node "decu" has no input "nope"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - ramp: {target: decu.nope, to: 1, over_s: 1}
