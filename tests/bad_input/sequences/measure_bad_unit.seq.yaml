# expect: Expected unit "s" for kind time_between
rig: ../../../configs/emfs_fuel.yaml
steps:
  - measure: {name: m, kind: time_between, unit: ms, over_s: 1, a: "EMFS_Fuel.$valid", b: "EMFS_Fuel.$timeout"}
