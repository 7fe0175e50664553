# expect: missing key "rig"
name: no rig
steps:
  - wait: 1
