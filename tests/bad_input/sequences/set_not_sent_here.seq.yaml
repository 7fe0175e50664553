# expect: could never act
rig: ../../../configs/emfs_fuel.yaml
roles: [ecu]
steps:
  - set: {target: EMFS_Fuel.FuelFlow, value: 10}
