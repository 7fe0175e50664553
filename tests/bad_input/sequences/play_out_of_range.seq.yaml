# expect: expected a value from 0 to 120
rig: ../../../configs/emfs_fuel.yaml
steps:
  - play: {file: helper/stim_high.csv, time: t, targets: {pla: decu.pla_deg}}
