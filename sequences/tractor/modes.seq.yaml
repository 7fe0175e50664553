# The VCU's mode logic in the loop (seed 004 sec. 3.1.1) on the charge-sustaining drive cycle of
# configs/tractor_drive_cycle.yaml: ECE R15 (195 s, its 50 km/h segment limited to 40 km/h) at
# 44,000 lb from SOC 33 %, the brake pedal in the decelerations, the park switch in the two long
# idles. Every cycle: SOC above 30 % (charge sustaining: "the state of charge ... is always
# maintained at 30%", sec. 3), no safe state. Over the cycle: each mode entered (Start, Accelerate,
# Cruise, Brake, ParkCharge, as VCU_TractorStatus.VCU_OperatingMode shows), the SOC at the end at
# least its start (33 %). Measured: lowest SOC 31.9 %, 37.3 % at the end.
name: tractor modes
rig: ../../configs/tractor_drive_cycle.yaml
tags: [tractor, modes, drive_cycle]
preconditions:
  - {condition: "VCU_TractorStatus.$valid == 1 and BMS_Battery.$valid == 1", timeout_s: 1}
constraints:
  - {name: "SOC above 30 %", condition: "BMS_Battery.Batt_SOC > 30"}
  - {name: no safe state, condition: 'VCU_TractorStatus.VCU_OperatingMode != "SafeState"'}
  - {name: no timeouts, condition: "stats.timeouts == 0"}
steps:
  - measure:
      over_s: 194
      measurements:
        - {name: Start entered, kind: max, equals: 1, value: 'VCU_TractorStatus.VCU_OperatingMode == "Start"'}
        - {name: Accelerate entered, kind: max, equals: 1,
           value: 'VCU_TractorStatus.VCU_OperatingMode == "Accelerate"'}
        - {name: Cruise entered, kind: max, equals: 1,
           value: 'VCU_TractorStatus.VCU_OperatingMode == "Cruise"'}
        - {name: Brake entered, kind: max, equals: 1, value: 'VCU_TractorStatus.VCU_OperatingMode == "Brake"'}
        - {name: ParkCharge entered, kind: max, equals: 1,
           value: 'VCU_TractorStatus.VCU_OperatingMode == "ParkCharge"'}
        - {name: lowest SOC, kind: min, unit: "%", low: 30, value: BMS_Battery.Batt_SOC}
  - measure: {name: SOC at the end, kind: value_at, unit: "%", low: 33, value: BMS_Battery.Batt_SOC}
