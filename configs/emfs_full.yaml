# The AGT-1500 EMFS rig (seed 003): the DECU (fuel flow + IGV/PTS position loops + safe state)
# against the whole EMFS plant (IGV and PTS electro-hydraulic servos, fuel metering, 9 bar supply,
# rig sensors) over dbc/agt1500_emfs.dbc.
#
#   rig run configs/emfs_full.yaml                                  both roles, local bus, virtual time
#   rig run configs/emfs_full.yaml --role plant --clock wall --bus socketcan:vcan0   against a real DECU
name: emfs_full
description: DECU position and fuel loops against the full EMFS plant; PLA steps from the bench operator
dbc: [../dbc/agt1500_emfs.dbc]
bus: local:emfs_full
clock: virtual
period_us: 1000
duration_s: 20
log:
  path: runs/{name}-{roles}-{stamp}.mcap
  nodes_every_ms: 10

roles:
  plant:
    nodes: [emfs, operator]
  ecu:
    nodes: [decu]

nodes:
  emfs:
    model: emfs.plant
    inputs:
      igv_voltage_v: DECU_ActuatorCmd.IGV_SolenoidVoltage
      pts_voltage_v: DECU_ActuatorCmd.PTS_SolenoidVoltage
      fuel_command_v: DECU_FuelCmd.FuelMeterCmd
      cutoff: DECU_FuelCmd.CutoffSolenoid
      backup: DECU_FuelCmd.BackupFlowSolenoid
    outputs:
      igv_position_mm: EMFS_Actuators.IGV_Position
      pts_position_mm: EMFS_Actuators.PTS_Position
      igv_spool_mm: EMFS_Actuators.IGV_SpoolPosition
      pts_spool_mm: EMFS_Actuators.PTS_SpoolPosition
      flow_pph: EMFS_Fuel.FuelFlow
      flow_v: EMFS_Fuel.FuelFlowVoltage
      valve_pct: EMFS_Fuel.MeteringValvePosition
      supply_pressure_bar: EMFS_Supply.SupplyPressure
      pump_speed_rpm: EMFS_Supply.PumpSpeed
  operator:
    model: profile
    params:
      outputs:
        pla_deg: {unit: deg, points: [[0, 10], [6, 10], [6.01, 34], [12, 34], [12.01, 64], [16, 64], [17, 20]]}
        run: {unit: "-", interpolate: step, points: [[0, 0], [1, 1]]}
    outputs:
      pla_deg: RIG_Operator.PowerLeverAngle
      run: RIG_Operator.EngineRunRequest
  decu:
    model: decu
    period_us: 10000
    inputs:
      pla_deg: RIG_Operator.PowerLeverAngle
      pla_valid: RIG_Operator.$valid
      run_request: RIG_Operator.EngineRunRequest
      flow_pph: EMFS_Fuel.FuelFlow
      flow_valid: EMFS_Fuel.$valid
      igv_position_mm: EMFS_Actuators.IGV_Position
      pts_position_mm: EMFS_Actuators.PTS_Position
      positions_valid: EMFS_Actuators.$valid
      positions_e2e: EMFS_Actuators.$e2e
    outputs:
      command_v: DECU_FuelCmd.FuelMeterCmd
      cutoff: DECU_FuelCmd.CutoffSolenoid
      igv_voltage_v: DECU_ActuatorCmd.IGV_SolenoidVoltage
      pts_voltage_v: DECU_ActuatorCmd.PTS_SolenoidVoltage
      demand_pph: DECU_Status.FuelFlowDemand
      mode: DECU_Status.DECU_Mode
      fault: DECU_Status.DECU_FaultCode
