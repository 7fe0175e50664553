# expect: unknown fault kind "melt"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - fault: {kind: melt, message: EMFS_Fuel}
