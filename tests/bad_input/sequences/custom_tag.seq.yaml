# expect: YAML tag "!env" is not allowed
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait: !env WAIT
