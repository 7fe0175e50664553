# expect: YAML tag "!!python/object/apply:os.system" is not allowed
rig: ../../../configs/emfs_fuel.yaml
steps:
  - log: !!python/object/apply:os.system ["echo owned"]
