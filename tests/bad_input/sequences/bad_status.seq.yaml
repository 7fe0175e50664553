# expect: unknown status "$bogus"
rig: ../../../configs/emfs_fuel.yaml
steps:
  - wait_until: {condition: "EMFS_Fuel.$bogus == 1", timeout_s: 1}
