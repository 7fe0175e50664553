# Plot layout of the EMFS fuel-flow loop (seed 003): the DECU's fuel-flow loop against the fuel
# metering system, drawn by `rig plot LOG` for runs of emfs_fuel.yaml and of the configs listed below.
# Schema: rig/plot.py (panels of title, quantity, series of ref "M.S|node:n.port", label, step, optional).
configs: [emfs_full.yaml]
panels:
  - title: Power lever
    quantity: angle
    series:
      - {ref: "RIG_Operator.PowerLeverAngle|node:operator.pla_deg", label: power lever angle}
  - title: Fuel flow
    quantity: fuel flow
    series:
      - {ref: "DECU_Status.FuelFlowDemand|node:decu.demand_pph", label: demand (DECU)}
      - {ref: "EMFS_Fuel.FuelFlow|node:fms.flow_pph", label: flow (FMS)}
  - title: Fuel metering command
    quantity: voltage
    series:
      - {ref: "DECU_FuelCmd.FuelMeterCmd|node:decu.command_v", label: FMS command}
