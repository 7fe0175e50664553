# expect: unknown message "EMFS_Nope"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - fault: {kind: drop, message: EMFS_Nope, duration_s: 1}
