# expect: wait (seconds): expected a number, but got 'long'
rig: ../../../configs/emfs_fuel.yaml
parameters: {t: [1, long]}
steps:
  - wait: "{t}"
