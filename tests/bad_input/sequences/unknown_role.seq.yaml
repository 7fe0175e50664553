# expect: unknown role "hil"
rig: ../../../configs/emfs_fuel.yaml
roles: [hil]
steps:
  - wait: 1
