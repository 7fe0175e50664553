# expect: constraint "a" twice
rig: ../../../configs/emfs_fuel.yaml
constraints:
  - {name: a, condition: "stats.timeouts == 0"}
  - {name: a, condition: "stats.overruns == 0"}
