# expect: column "pla": expected a finite number
# names: helper/stim_bad.csv
rig: ../../../configs/emfs_fuel.yaml
steps:
  - play: {file: helper/stim_bad.csv, time: t, targets: {pla: decu.pla_deg}}
