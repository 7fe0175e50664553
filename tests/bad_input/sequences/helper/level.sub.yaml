# a sub-sequence for the call cases (not a corpus file)
rig: ../../../../configs/emfs_fuel.yaml
parameters: {level: [1]}
steps:
  - wait_until: {condition: "EMFS_Fuel.FuelFlow > {level}", timeout_s: 1}
