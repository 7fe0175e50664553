# expect: suspend: unknown constraint "no overruns"
rig: ../../../configs/emfs_fuel.yaml
constraints:
  - {name: no timeouts, condition: "stats.timeouts == 0"}
steps:
  - suspend: {constraints: [no overruns], steps: [{wait: 1}]}
