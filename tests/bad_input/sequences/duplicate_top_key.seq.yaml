# expect: duplicate key "steps"
rig: ../../../configs/emfs_fuel.yaml
steps: []
steps: []
