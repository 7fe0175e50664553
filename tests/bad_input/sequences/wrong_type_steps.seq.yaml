# expect: steps: expected a list
rig: ../../../configs/emfs_fuel.yaml
steps:
  set: {target: RIG_Operator.PowerLeverAngle, value: 30}
