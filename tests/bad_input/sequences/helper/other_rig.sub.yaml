rig: ../../../../configs/emfs_full.yaml
steps:
  - wait: 1
