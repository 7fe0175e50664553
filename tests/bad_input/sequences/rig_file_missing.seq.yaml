# expect: rig config "../nowhere/rig.yaml" not found
rig: ../nowhere/rig.yaml
steps:
  - wait: 1
