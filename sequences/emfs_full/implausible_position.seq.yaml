# EMFS_Actuators reporting an implausible IGV position (80 mm, beyond its 60 mm stroke, valid CRC):
# the DECU enters its safe state with FAULT_IGV_OUT_OF_RANGE (3) within the stated time.
name: emfs_full implausible position
rig: ../../configs/emfs_full.yaml
tags: [emfs, safe_state, fault]
steps:
  - set: {target: RIG_Operator.PowerLeverAngle, value: 60}
  - wait: 4
  - fault: {kind: set, message: EMFS_Actuators, signal: IGV_Position, value: 80}
  - measure: {name: safe state after, kind: time_between, over_s: 0.3, unit: s, high: 0.141,
              a: "1", b: "DECU_Status.DECU_Mode == 2"}
  - measure: {name: fault code, kind: value_at, equals: 3, value: DECU_Status.DECU_FaultCode}
