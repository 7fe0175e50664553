# expect: unknown node "nobody"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - release: node:nobody.x
