# The grade effect of seed 004 sec. 4 (fig. 4.6) on configs/tractor_grade.yaml: 44,000 lb, 25 km/h
# demanded; once the tractor cruises (30 s) the road grade rises to 10 % (5.71 deg) or 20 % (11.31 deg)
# in 5 s (a ramp of the powertrain's grade input). The thesis: "maintaining the desired constant speed
# of 25 kmph after a slight decrease in the vehicle speed up to the road grade of 10 %. There is a
# reduction in the vehicle speed before attaining constant speed at the 20 %." Both grades: cruising
# at 25 km/h +-2 % before the grade; from then on, every cycle, no stall (>= 21 km/h: a dip of at
# most 4 km/h) and, at 10 %, a slight dip only (>= 24 km/h); a constant speed at the end
# (peak-to-peak <= 2 km/h over 50-60 s) and, at 10 %, back within +-2 % of 25 km/h (the measurement is
# 0 at 20 %). Measured: lowest 24.6 / 21.9 km/h; at 20 % the motor holds ~25 km/h until its SOC
# reserve (~53 s), then the engine alone slowly loses speed (23.3 km/h at 60 s). 60,000 lb:
# tests/test_tractor_closed_loop.py (the same checks from the road profile).
name: tractor grade
rig: ../../configs/tractor_grade.yaml
tags: [tractor, grade]
parameters:
  grade_deg: [5.71, 11.31]
setup:
  - wait: 25  # the launch to 25 km/h; the constraints are watched from here on
preconditions:
  - {condition: "VCU_TractorStatus.$valid == 1 and RIG_TractorVehicle.$valid == 1", timeout_s: 1}
constraints:
  - {name: no safe state, condition: 'VCU_TractorStatus.VCU_OperatingMode != "SafeState"'}
  - {name: no timeouts, condition: "stats.timeouts == 0"}
  - {name: "no stall: >= 21 km/h", condition: "RIG_TractorVehicle.Veh_GroundSpeed >= 21"}
  - name: "10 %: a slight dip only, >= 24 km/h"
    condition: "RIG_TractorVehicle.Veh_GroundSpeed >= 24 or {grade_deg} > 6"
steps:
  - measure: {name: cruising at 25 km/h, kind: max_error, over_s: 5, unit: km/h, high: 0.5,
              actual: RIG_TractorVehicle.Veh_GroundSpeed, reference: 25}
  - ramp: {target: powertrain.grade_deg, to: "{grade_deg}", over_s: 5}
  - measure: {name: lowest speed after the ramp, kind: min, over_s: 15, unit: km/h, low: 21,
              value: RIG_TractorVehicle.Veh_GroundSpeed}
  - measure:
      over_s: 10
      measurements:
        - {name: constant speed, kind: peak_to_peak, unit: km/h, high: 2,
           value: RIG_TractorVehicle.Veh_GroundSpeed}
        - {name: "10 %: back at 25 km/h +-2 % (0 at 20 %)", kind: max, unit: km/h, high: 0.5,
           value: "abs(RIG_TractorVehicle.Veh_GroundSpeed - 25) * ({grade_deg} < 6)"}
