# expect: may not call itself
rig: ../../../configs/emfs_fuel.yaml
steps:
  - call: {sequence: call_itself.seq.yaml}
