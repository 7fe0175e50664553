# expect: unknown signal "DECU_Status.Demand"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - measure: {name: demand, kind: mean, over_s: 1, value: "DECU_Status.Demand * 2"}
