# expect: tags: expected a list
rig: ../../../configs/emfs_fuel.yaml
tags: emfs
steps:
  - wait: 1
