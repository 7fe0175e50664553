# expect: unknown parameter "nope"
rig: ../../../configs/emfs_fuel.yaml
params: {decu: {nope: 1}}
steps:
  - wait: 1
