# The 30 -> 60 km/h step of seed 004 sec. 4 a on configs/tractor.yaml (2200 kg, Table II; the driver
# profile steps the demand at 10 s): rise time 3.12 s, settling time 3.6 s, steady-state error 0.022
# "at Kp = 2.2 and Ki = 0.008", each +-20 % (the issue's margin). Measured on the ground speed as the
# VCU receives it (RIG_TractorVehicle.Veh_GroundSpeed, 10 ms): the rise from 10 % to 90 % of the step
# from 30 km/h to the thesis' final value 60 x (1 - 0.022) = 58.68 km/h, the settling time into
# +-2 % of it, the steady-state error (60 - v) / 60 as the mean over 19-20 s (the pytest twin,
# tests/test_tractor_closed_loop.py, takes the final value from the run: the same figures).
name: tractor speed step
rig: ../../configs/tractor.yaml
tags: [tractor, step]
preconditions:
  - {condition: "VCU_TractorStatus.$valid == 1 and RIG_TractorVehicle.$valid == 1", timeout_s: 1}
constraints:
  - {name: no safe state, condition: 'VCU_TractorStatus.VCU_OperatingMode != "SafeState"'}
  - {name: no timeouts, condition: "stats.timeouts == 0"}
steps:
  - wait_until: {condition: "RIG_TractorDriver.Drv_SpeedDemand > 45", timeout_s: 11}  # the step at 10 s
  - measure:
      over_s: 9
      measurements:
        - {name: rise time, kind: rise_time, unit: s, equals: 3.12, tolerance: 0.624, initial: 30,
           final: 58.68, value: RIG_TractorVehicle.Veh_GroundSpeed}
        - {name: settling time, kind: settling_time, unit: s, equals: 3.6, tolerance: 0.72, final: 58.68,
           value: RIG_TractorVehicle.Veh_GroundSpeed}
  - measure: {name: steady-state error, kind: mean, over_s: 1, unit: "-", equals: 0.022, tolerance: 0.0044,
              value: "(60 - RIG_TractorVehicle.Veh_GroundSpeed) / 60"}
