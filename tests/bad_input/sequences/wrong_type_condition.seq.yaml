# expect: expected an expression (a string)
rig: ../../../configs/emfs_fuel.yaml
steps:
  - hold: {condition: [a, b], duration_s: 1}
