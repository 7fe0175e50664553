# expect: less than or equal to 120
rig: ../../../configs/emfs_fuel.yaml
steps:
  - set: {target: RIG_Operator.PowerLeverAngle, value: 500}
