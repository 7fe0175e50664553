# expect: duplicate key "duration_s" (first at line
# duration_s twice: the last one used to win silently
name: emfs_fuel
dbc: [../../../dbc/agt1500_emfs.dbc]
bus: local:emfs_bad
clock: virtual
period_us: 1000
duration_s: 1
log:
  path: runs/{name}-{roles}-{stamp}.mcap
duration_s: 30
roles:
  plant:
    nodes: [fms, operator]
    rest_bus:
      EMFS_Actuators: {IGV_Position: 30.0, PTS_Position: 30.0}
      EMFS_Supply: {SupplyPressure: 9.0, PumpSpeed: 3000.0}
  ecu:
    nodes: [decu]
    rest_bus:
      DECU_ActuatorCmd: {IGV_SolenoidVoltage: 5.5, PTS_SolenoidVoltage: 3.3}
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
