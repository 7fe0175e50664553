# expect: unknown signal "stats.frames"
rig: ../../../configs/emfs_fuel.yaml
constraints:
  - {name: frames, condition: "stats.frames == 0"}
steps:
  - wait: 1
