# expect: params: unknown node "dcu"
rig: ../../../configs/emfs_fuel.yaml
params: {dcu: {pla_rate_deg_s: 1}}
steps:
  - wait: 1
