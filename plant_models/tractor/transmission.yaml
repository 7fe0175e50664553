# 5-speed automatic transmission of the tractor with its shift logic and the final drive
# (seed 004 section 3.6, eqs 3.5-3.8, Figs 3.22-3.25). The planetary gear set "is assumed to shift
# to the desired gear instantaneously"; inertia and stiffness are neglected: an ideal gear ratio.
#   T_out = Np T_turb   (3.5)      w_out = w_turb / Np   (3.6)
# The thresholds of eq 3.8 as printed do not make a working shift map: the down threshold of 4th
# (40 km/h) lies above the up threshold of 3rd (35), and the one of 5th (55) above the up threshold
# of 4th (45), so at any speed in 35-40 or 45-55 km/h the gears would alternate every evaluation;
# 2nd and 3rd shift down exactly where 1st and 2nd shift up (10, 25): no band at all. The logic
# keeps the printed values and shifts down from gear g below the smaller of its printed down
# threshold and (the up threshold of gear g-1) - shift_hysteresis_kph. At full throttle that is
# 8 / 23 / 33 / 43 km/h for 2nd-5th (the printed 10 / 25 / 40 / 55 would chatter).
# The thesis prints one threshold per gear but says the shift follows "vehicle speed and throttle
# angle demand"; the printed values are taken as the full-throttle ones (its simulations accelerate
# at high demand), and at part throttle the up thresholds come down linearly to
# zero_throttle_upshift_fraction of them (earlier upshifts at light load, as every automatic does).
gear_ratios:
  value: [5.0, 0.0, 5.0, 2.5, 1.5, 1.0, 0.5]
  unit: "- (gears -1, 0, 1, 2, 3, 4, 5)"
  source: "seed 004 eq 3.7: Np(-1, 0, 1, 2, 3, 4, 5) = {5, 0, 5, 2.5, 1.5, 1.0, 0.5} (John Deere DF 250);
    -1 turns the output the other way"
upshift_speeds_kph:
  value: [-30.0, 0.0, 10.0, 25.0, 35.0, 45.0, 75.0]
  unit: "km/h (gears -1, 0, 1, 2, 3, 4, 5)"
  source: "seed 004 eq 3.8 up threshold, 'gear number vs maximum vehicle speed'; 5th (75) and reverse
    (-30) are maximum speeds, no shift"
downshift_speeds_kph:
  value: [0.0, 0.0, 0.0, 10.0, 25.0, 40.0, 55.0]
  unit: "km/h (gears -1, 0, 1, 2, 3, 4, 5)"
  source: "seed 004 eq 3.8 down threshold; capped below the up threshold of the gear beneath by
    shift_hysteresis_kph (see the header)"
shift_hysteresis_kph:
  value: 2.0
  unit: "km/h"
  source: "chosen: smallest band between an upshift and the downshift back (0.56 m/s: more than the speed
    change of an ideal shift's torque step at 44,000 lb over a few 10 ms cycles)"
zero_throttle_upshift_fraction:
  value: 0.6
  unit: "-"
  source: "chosen: up thresholds at 0 % throttle demand as a fraction of the printed (100 %) ones, linear
    in between; the thesis' source model (ref 8, the Simulink autotrans shift map) upshifts at
    zero throttle at 25-50 % of its full-throttle speeds, a heavy tractor later"
final_drive_ratio:
  value: 5.9
  unit: "-"
  source: "chosen (seed 004 prints none) for Table III: at full power in 1st (engine 1220 / 1490 / 2050
    r/min at 7.81 / 9.54 / 13.13 km/h, the motor adding its envelope torque, TC locked) the plant's drawbar
    pull is 96.7 / 93.6 / 77.7 kN against the thesis' 93.3 / 91.6 / 79.5 (tests/test_tractor_powertrain.py);
    it also lets the engine reach every up threshold of eq 3.8 below its 2350 r/min high idle (2nd at 25
    km/h: 1957 r/min), which 8.8 (rated speed at 45 km/h in 4th) did not: 2nd topped out at 20 km/h"
substep_s:
  value: 1.0e-2
  unit: "s"
  source: "seed 004 section 4: sample time Ts = 0.01 s, the period at which the shift logic is evaluated"
