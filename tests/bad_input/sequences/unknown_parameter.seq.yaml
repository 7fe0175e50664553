# expect: unknown parameter "pla" in "{pla}"
rig: ../../../configs/emfs_fuel.yaml
parameters: {pla_deg: [30]}
steps:
  - set: {target: RIG_Operator.PowerLeverAngle, value: "{pla}"}
