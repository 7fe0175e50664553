# expect: no choice "Flying"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - hold: {condition: 'DECU_Status.DECU_Mode == "Flying"', duration_s: 1}
