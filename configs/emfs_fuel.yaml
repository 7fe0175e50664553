# First closed loop of the AGT-1500 EMFS rig (seed 003): DECU fuel-flow loop against the fuel
# metering system's transfer function (eq 35), over CAN with the dbc/agt1500_emfs.dbc contract.
#
#   rig run configs/emfs_fuel.yaml                      both roles in one process, virtual bus + time
#   rig run configs/emfs_fuel.yaml --role plant --bus socketcan:vcan0 --clock wall
#   rig run configs/emfs_fuel.yaml --role ecu   --bus socketcan:vcan0 --clock wall
name: emfs_fuel
description: DECU fuel-flow loop (PLA schedule + PI) against the FMS black-box model, PLA steps from the bench operator
dbc: [../dbc/agt1500_emfs.dbc]
bus: local:emfs
clock: virtual
period_us: 1000
duration_s: 30
log:
  path: runs/{name}-{roles}-{stamp}.mcap
  compression: zstd
  nodes_every_ms: 10

roles:
  plant:                      # the rig: FMS plant, the bench operator, and the rest of the EMFS bus
    nodes: [fms, operator]
    rest_bus:
      EMFS_Actuators: {IGV_Position: 30.0, PTS_Position: 30.0}    # IGV/PTS servos: later issue
      EMFS_Supply: {SupplyPressure: 9.0, PumpSpeed: 3000.0}       # regulated at 9 bar (seed 003 III.A)
  ecu:                        # the DECU as a virtual ECU; replace by the real one on a real bus
    nodes: [decu]
    rest_bus:
      DECU_ActuatorCmd: {IGV_SolenoidVoltage: 5.5, PTS_SolenoidVoltage: 3.3}   # null voltages: hold

nodes:
  fms:
    model: emfs.fuel_metering
    inputs:
      command_v: DECU_FuelCmd.FuelMeterCmd
      cutoff: DECU_FuelCmd.CutoffSolenoid
      backup: DECU_FuelCmd.BackupFlowSolenoid
    outputs:
      flow_pph: EMFS_Fuel.FuelFlow
      flow_v: EMFS_Fuel.FuelFlowVoltage
      valve_pct: EMFS_Fuel.MeteringValvePosition
  operator:
    model: profile
    params:
      outputs:
        pla_deg: {unit: deg, points: [[0, 10], [8, 10], [9, 90], [18, 90], [19, 30]]}
        run: {unit: "-", interpolate: step, points: [[0, 0], [1, 1]]}
    outputs:
      pla_deg: RIG_Operator.PowerLeverAngle
      run: RIG_Operator.EngineRunRequest
  decu:
    model: decu.fuel_flow
    period_us: 10000
    inputs:
      pla_deg: RIG_Operator.PowerLeverAngle
      pla_valid: RIG_Operator.$valid
      run_request: RIG_Operator.EngineRunRequest
      flow_pph: EMFS_Fuel.FuelFlow
      flow_valid: EMFS_Fuel.$valid
    outputs:
      command_v: DECU_FuelCmd.FuelMeterCmd
      cutoff: DECU_FuelCmd.CutoffSolenoid
      demand_pph: DECU_Status.FuelFlowDemand
      mode: DECU_Status.DECU_Mode
      fault: DECU_Status.DECU_FaultCode
