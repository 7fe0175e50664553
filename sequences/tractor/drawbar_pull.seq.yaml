# Table III of seed 004 (sec. 5): the drawbar pull of the thesis' model, 93.3 / 91.6 / 79.5 kN at
# 7.81 / 9.54 / 13.13 km/h, 44,000 lb (configs/tractor_grade.yaml), good concrete (C = 20 lb per
# 1000 lb: rolling coefficient 0.02), +-10 %, with the VCU closing the loop: the driver holds the test
# speed, the range hold keeps 1st (powertrain.gear_limit 1, as a Nebraska test runs in a chosen gear,
# tests/test_tractor_powertrain.py), and a load car pulls on the drawbar (powertrain.drawbar_load_kn).
# At each speed: at 90 % of the thesis' pull the tractor holds the speed (within 3 %) and the drawbar
# force measured is the pull; at 110 % it cannot (the speed falls by more than 5 % within 2 s; the
# diesel's torque rise below rated speed then holds 13.13 km/h's overload ~10 % lower): the tractor's
# maximum pull lies within +-10 % of Table III. The plant alone gives 96.7 / 93.6 / 77.7 kN. The battery
# starts charged (90 %): the motor's share at full pull costs ~1 % SOC per second.
name: tractor drawbar pull
rig: ../../configs/tractor_grade.yaml
tags: [tractor, drawbar]
params:
  # a charged battery: the motor's assist at full pull takes ~1 % SOC per second (the thesis' pack)
  powertrain: {vehicle.rolling_coefficient: 0.02, battery.initial_soc_pct: 90}
  road: {outputs: {grade_deg: {unit: deg, points: [[0, 0]]}}}
preconditions:
  - {condition: "VCU_TractorStatus.$valid == 1 and RIG_TractorVehicle.$valid == 1", timeout_s: 1}
constraints:
  - {name: no safe state, condition: 'VCU_TractorStatus.VCU_OperatingMode != "SafeState"'}
  - {name: no timeouts, condition: "stats.timeouts == 0"}
  - {name: in 1st, condition: "TCU_Feedback.Trans_Gear <= 1"}
steps:
  - set: {target: powertrain.gear_limit, value: 1}
  - set: {target: RIG_TractorDriver.Drv_SpeedDemand, value: 7.81}
  - wait: 15
  # 7.81 km/h: 93.3 kN
  - ramp: {target: powertrain.drawbar_load_kn, to: 83.97, over_s: 10}
  - wait: 6
  - name: 7.81 km/h at 90 % of 93.3 kN
    measure:
      over_s: 3
      measurements:
        - {name: "7.81 km/h: speed held", kind: max_error, unit: km/h, high: 0.234,
           actual: RIG_TractorVehicle.Veh_GroundSpeed, reference: 7.81}
        - {name: "7.81 km/h: drawbar pull", kind: mean, unit: kN, low: 83.97, high: 102.63,
           value: RIG_TractorVehicle.Veh_DrawbarForce}
  - ramp: {target: powertrain.drawbar_load_kn, to: 102.63, over_s: 1}
  - measure: {name: "7.81 km/h: not held at 110 % of 93.3 kN", kind: min, over_s: 2, unit: km/h, high: 7.42,
              value: RIG_TractorVehicle.Veh_GroundSpeed}
  - set: {target: powertrain.drawbar_load_kn, value: 0}
  - set: {target: RIG_TractorDriver.Drv_SpeedDemand, value: 9.54}
  - wait: 10
  # 9.54 km/h: 91.6 kN
  - ramp: {target: powertrain.drawbar_load_kn, to: 82.44, over_s: 10}
  - wait: 6
  - name: 9.54 km/h at 90 % of 91.6 kN
    measure:
      over_s: 3
      measurements:
        - {name: "9.54 km/h: speed held", kind: max_error, unit: km/h, high: 0.286,
           actual: RIG_TractorVehicle.Veh_GroundSpeed, reference: 9.54}
        - {name: "9.54 km/h: drawbar pull", kind: mean, unit: kN, low: 82.44, high: 100.76,
           value: RIG_TractorVehicle.Veh_DrawbarForce}
  - ramp: {target: powertrain.drawbar_load_kn, to: 100.76, over_s: 1}
  - measure: {name: "9.54 km/h: not held at 110 % of 91.6 kN", kind: min, over_s: 2, unit: km/h, high: 9.06,
              value: RIG_TractorVehicle.Veh_GroundSpeed}
  - set: {target: powertrain.drawbar_load_kn, value: 0}
  - set: {target: RIG_TractorDriver.Drv_SpeedDemand, value: 13.13}
  - wait: 10
  # 13.13 km/h: 79.5 kN
  - ramp: {target: powertrain.drawbar_load_kn, to: 71.55, over_s: 10}
  - wait: 6
  - name: 13.13 km/h at 90 % of 79.5 kN
    measure:
      over_s: 3
      measurements:
        - {name: "13.13 km/h: speed held", kind: max_error, unit: km/h, high: 0.394,
           actual: RIG_TractorVehicle.Veh_GroundSpeed, reference: 13.13}
        - {name: "13.13 km/h: drawbar pull", kind: mean, unit: kN, low: 71.55, high: 87.45,
           value: RIG_TractorVehicle.Veh_DrawbarForce}
  - ramp: {target: powertrain.drawbar_load_kn, to: 87.45, over_s: 1}
  - measure: {name: "13.13 km/h: not held at 110 % of 79.5 kN", kind: min, over_s: 2, unit: km/h, high: 12.47,
              value: RIG_TractorVehicle.Veh_GroundSpeed}
  - set: {target: powertrain.drawbar_load_kn, value: 0}
