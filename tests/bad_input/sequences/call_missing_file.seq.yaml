# expect: call: sequence file "nowhere.seq.yaml" not found
rig: ../../../configs/emfs_fuel.yaml
steps:
  - call: {sequence: nowhere.seq.yaml}
