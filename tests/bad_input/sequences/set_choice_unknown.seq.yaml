# expect: unknown value "Sprint"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - set: {target: RIG_Operator.EngineRunRequest, value: Sprint}
