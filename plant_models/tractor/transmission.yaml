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
# Shift-busyness control (the rig's TCU; transmission.py): without it the closed loop hunts 3<->4 and
# 4<->5 while accelerating (the VCU's ICE speed loop moves the throttle after each shift and with it
# the part-throttle thresholds) and 3<->4 / 1<->2 at full throttle on 10 % / 20 % grades at 44,000 lb
# (the upshifted gear cannot hold the speed). Every automatic has such a control; the thesis' shifts
# stay ideal and instantaneous, only the decision changes.
shift_dwell_s:
  value: 1.5
  unit: "s"
  source: "chosen: minimum time in a gear after a shift before a shift the other way (shifts the same way,
    a kick-down or an acceleration through the gears, stay allowed); longer than the VCU's speed loop
    needs to settle the throttle after a ratio step (~1 s), short enough that a real slow-down still
    shifts down in time (44,000 lb at full load on 20 % loses 0.9 m/s^2: 4.9 km/h in 1.5 s)"
shift_throttle_filter_s:
  value: 0.5
  unit: "s"
  source: "chosen: time constant of the first-order low-pass on the throttle demand the shift map reads;
    a throttle step after a shift moves the thresholds by 63 % only after 0.5 s (95 % at the end of the
    dwell), so it cannot move the threshold back across the speed at once; a full kick-down (0 -> 100 %)
    at 7.5 km/h in 2nd comes after 1.04 s. In configs/tractor.yaml either rule alone cuts the 95 gear
    changes of 20 s to 7 (dwell alone: 11)"
upshift_inhibit_throttle_pct:
  value: 90.0
  unit: "%"
  source: "chosen: throttle demand (filtered) at or above which the upshift inhibit under load acts:
    the driver (VCU) asks for nearly all the power"
upshift_inhibit_accel_mps2:
  value: 0.1
  unit: "m/s^2"
  source: "chosen: below this the vehicle is not accelerating (0.36 km/h per s): no upshift at high demand
    (on 10 % at 44,000 lb 3rd reaches 35 km/h at 0.05 m/s^2 and 4th then loses 0.5 m/s^2); and a
    downshift taken there holds the lower gear until the demand falls or the load has fallen by the
    upper gear's deficit (on 20 % 2nd at 8 km/h loses 0.9 m/s^2, 1st gains 1.3: 1st holds the speed)"
