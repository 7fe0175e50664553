# expect: stimulus file "nowhere.csv" not found
rig: ../../../configs/emfs_fuel.yaml
steps:
  - play: {file: nowhere.csv, time: t, targets: {pla: decu.pla_deg}}
