# expect: unmatched "{"
rig: ../../../configs/emfs_fuel.yaml
parameters: {x: [1]}
steps:
  - log: "value {x"
