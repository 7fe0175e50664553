# expect: missing key "value"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - measure: {name: m, kind: max, over_s: 1}
