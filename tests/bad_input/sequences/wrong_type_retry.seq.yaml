# expect: retry: expected a whole number from 0 to 100
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait: 1
    retry: many
