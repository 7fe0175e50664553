# PLA steps from ground idle: the fuel flow follows the DECU's demand (seed 003 fuel loop, eq 35).
# Limit: after 3 s of settling the RMS error between the FMS flow and the demand is below 1 PPH
# (measured 0.05 PPH at 30 deg; the DBC resolution of FuelFlow is 0.1 PPH).
name: emfs_fuel pla steps
description: PLA steps; the flow tracks the DECU's demand
rig: ../../configs/emfs_fuel.yaml
tags: [emfs, fuel]
parameters:
  pla_deg: [30, 60, 90]
preconditions:
  - {condition: "EMFS_Fuel.$valid == 1 and RIG_Operator.$valid == 1", timeout_s: 2}
  - {condition: 'DECU_Status.DECU_Mode == 1', timeout_s: 2}
constraints:
  - {name: no E2E errors, condition: "stats.e2e_errors == 0"}
  - {name: no timeouts, condition: "stats.timeouts == 0"}
  - {name: no DECU fault, condition: "DECU_Status.DECU_FaultCode == 0"}
steps:
  - set: {target: RIG_Operator.PowerLeverAngle, value: "{pla_deg}"}
  - wait_until: {condition: "DECU_Status.FuelFlowDemand > 200 and abs(EMFS_Fuel.FuelFlow - DECU_Status.FuelFlowDemand) < 5", timeout_s: 5}
  - wait: 3
  - measure: {name: flow tracking error, kind: rms_error, over_s: 3, unit: PPH, high: 1.0,
              actual: EMFS_Fuel.FuelFlow, reference: DECU_Status.FuelFlowDemand}
