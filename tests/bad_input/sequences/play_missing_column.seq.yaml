# expect: no column "pla_deg"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - play: {file: helper/stim.csv, time: t, targets: {pla_deg: decu.pla_deg}}
