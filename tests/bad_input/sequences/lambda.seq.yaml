# expect: lambdas are not allowed
rig: ../../../configs/emfs_fuel.yaml
steps:
  - measure: {name: x, kind: value_at, value: "(lambda: 1)"}
