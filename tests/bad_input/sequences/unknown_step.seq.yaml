# expect: unknown step kind "sett"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - sett: {target: RIG_Operator.PowerLeverAngle, value: 30}
