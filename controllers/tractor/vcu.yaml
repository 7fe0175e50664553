# Calibration of the tractor VCU (controllers/tractor/vcu.py), seed 004 (Dere 2017) sec. 3.1 and 4.
# "seed 004 ..." marks the thesis' values; "chosen: ..." marks the VCU's own calibration where the thesis
# is silent (with the reason). Driveline and engine data below are the VCU's OWN estimates of the
# tractor (as a VCU calibrator has them from data sheets), never read from the plant's files.
#
# --- mode logic (sec. 3.1.1) ----------------------------------------------------------------------
mode_logic_ts_s:
  value: 0.1
  unit: "s"
  source: "seed 004 sec. 4 controller parameters: Control Mode Logic TS = 0.1"
speed_buffer_length:
  value: 10
  unit: "samples"
  source: "chosen: the oldspeed buffer (sec. 3.1.1) holds 10 speeds at TS = 0.1 s, i.e. its mean is the speed
    of
    ~0.5 s ago; the thesis prints the function, not the buffer length"
start_soc_pct:
  value: 30.0
  unit: "%"
  source: "seed 004 sec. 3.1.1: in Start the motor drives from the battery when SOC > 30 %, else it starts the
    engine; Accelerate uses the motor only above it too (chosen, so that SOC stays above 30 %)"
motor_soc_reserve_pct:
  value: 2.0
  unit: "%"
  source: "chosen: the motor drives (Start) and assists (Accelerate) only above start_soc_pct + 2 %, so
    that a launch or an assist that begins just above 30 % ends above it too (charge sustaining: the
    thesis' 'SOC% ... is always maintained at 30%', sec. 3); below it the motor starts the engine"
start_exit_speed_kmh:
  value: 5.0
  unit: "km/h"
  source: "chosen: Start (the motor's launch) hands over to the drive mode at 5 km/h; the thesis names no
    speed"
accelerate_error_kmh:
  value: 3.0
  unit: "km/h"
  source: "chosen: Cruise -> Accelerate when the driver asks 3 km/h more than the speed (high power at the
    wheels)"
cruise_error_kmh:
  value: 1.5
  unit: "km/h"
  source: "chosen: Accelerate -> Cruise when the error is below 1.5 km/h ..."
speed_trend_kmh:
  value: 0.5
  unit: "km/h"
  source: "chosen: ... and the speed within 0.5 km/h of the speed buffer's mean (constant speed: 'constant
    power
    is needed at the wheels'); Cruise -> Accelerate also when the speed falls 0.5 km/h below the mean (a
    hill)"
brake_on_pct:
  value: 5.0
  unit: "%"
  source: "chosen: Brake from 5 % pedal travel (the pedal sensor of sec. 3.1.1; a real pedal's switch point)
    ..."
brake_off_pct:
  value: 2.0
  unit: "%"
  source: "chosen: ... left below 2 % (hysteresis against pedal noise)"
park_max_speed_kmh:
  value: 1.0
  unit: "km/h"
  source: "chosen: ParkCharge only at (near) standstill; the park switch at speed brakes first"
high_power_accel_demand:
  value: 0.97
  unit: "-"
  source: "chosen: the speed PI's output a at or above 0.97 is the 'high power requirement at the wheels'
    of Accelerate (sec. 3.1.1) ..."
high_power_s:
  value: 0.5
  unit: "s"
  source: "chosen: ... held for 1.5 s: Cruise -> Accelerate, the motor's assist (a hill or a drawbar load at
    full power), after the power lock-up (lockup_delay_s, 1 s) has had its chance"
cruise_max_accel_demand:
  value: 0.95
  unit: "-"
  source: "chosen: Accelerate -> Cruise only below a = 0.95; locked for power, a is a torque and counts as
    a x (T_e + T_m) / T_e (in Cruise a stands for the engine alone: no torque step at the change) ..."
accelerate_min_s:
  value: 1.0
  unit: "s"
  source: "chosen: ... held for 1 s (no motor on / off chatter at a hill or a drawbar load)"
standstill_speed_kmh:
  value: 0.5
  unit: "km/h"
  source: "chosen: standstill for the range selector (Drive <-> Reverse) and the motor's engine start"
# --- vehicle-speed PI (sec. 3.1.2, sec. 4 a) --------------------------------------------------------
speed_filter_tau_s:
  value: 0.05
  unit: "s"
  source: "chosen: the speed sensor's low-pass (fig. 3.4: 'adds transport delay ... from the vehicle speed
    sensor'); the thesis prints no time constant"
speed_kp:
  value: 2.2
  unit: "1/(m/s)"
  source: "seed 004 sec. 4 a: Kp = 2.2 (the thesis prints no units; chosen: error in m/s, the unit of its
    vehicle
    dynamics eq. 3.9, output the acceleration demand 0..1: with the error in km/h the P offset at 60 km/h
    would be 3.6x smaller than the published steady-state error 0.022). The parameter list of sec. 4 says
    'Control Vehicle Speed Kp = 0.008, Ki = 0.4' (the original example's values)"
speed_ki:
  value: 0.008
  unit: "1/(m/s s)"
  source: "seed 004 sec. 4 a: the figures (rise 3.12 s, settling 3.6 s, steady-state error 0.022) are noted
    'at Kp
    = 2.2 and Ki = 0.008'; the same paragraph calls Ki = 0.08 the feasible value one sentence earlier (a
    discrepancy the thesis does not explain); 0.008 is the one the published figures belong to"
split_accel_demand:
  value: [0.0, 0.2, 0.5, 1.0]
  unit: "-"
  source: "chosen: breakpoints (acceleration demand a) of the power split look-up (sec. 3.1.2 'the required
    power
    is divided b/w motor and engine using lookup tables') ..."
split_engine_share:
  value: [1.0, 0.9, 0.8, 0.8]
  unit: "-"
  source: "seed 004 sec. 4 b: the engine produces approximately 80 % of the torque in acceleration, the motor
    the
    rest; chosen: at light demand the engine alone (the motor's share grows to 20 % by a = 0.5)"
engine_max_torque_nm:
  value: 1525.0
  unit: "Nm"
  source: "seed 004 sec. 4 b: the engine reaches its maximum torque 1525 Nm; with the motor's
    MG_TorqueAvailable
    the total that a = 1 stands for"
ice_speed_demand_torque_fraction:
  value: [0.0, 0.5, 0.8, 1.0]
  unit: "-"
  source: "chosen: breakpoints (the engine's torque share / 1525 Nm) of the engine speed demand ..."
ice_speed_demand_rpm:
  value: [800.0, 1100.0, 1480.0, 1700.0]
  unit: "r/min"
  source: "chosen (closed-loop calibration against sec. 4 a, configs/tractor.yaml,
    tests/test_tractor_closed_loop.py): from idle (800 r/min, sec. 3.1.5) to 1700 r/min: the open
    converter's impeller torque grows with the engine speed (eq. 3.2), so a speed demand is a torque demand;
    the top sets the acceleration of the 30 -> 60 km/h step (rise time: 1950 r/min gave 2.4 s with the TCU's
    shift-busyness control, 1650 r/min 3.2 s), the 0.8 point the demand a that holds 60 km/h (~1500 r/min
    with the generator charging) and so the P offset a / Kp (steady-state error: 0.019 with a straight [800,
    1200, 1900])"
# --- ICE (sec. 3.1.7, sec. 4) ---------------------------------------------------------------------
idle_speed_rpm:
  value: 800.0
  unit: "r/min"
  source: "seed 004 sec. 3.1.5: 800 rpm, the idle speed of the ICE"
engine_start_rpm:
  value: 600.0
  unit: "r/min"
  source: "seed 004 sec. 4: Control Engine Start RPM = 600"
engine_stop_rpm:
  value: 590.0
  unit: "r/min"
  source: "seed 004 sec. 4: Control Engine Stop RPM = 590"
park_charge_engine_speed_rpm:
  value: 900.0
  unit: "r/min"
  source: "chosen: sec. 3.1.7 'maintaining engine rpm little above the idle speed' in park-charge: 100 r/min
    above
    idle, so that the generator (enabled above 800 r/min) loads the engine"
ice_kp:
  value: 0.02
  unit: "1/unit"
  source: "seed 004 sec. 4: Control ICE Kp = 0.02 (thesis units; the error is r/min x ice_error_per_rpm,
    the output the throttle fraction 0..1, fig. 3.11 'converted into throttle opening fraction')"
ice_ki:
  value: 0.01
  unit: "1/(unit s)"
  source: "seed 004 sec. 4: Control ICE Ki = 0.01 (units as ice_kp)"
ice_error_per_rpm:
  value: 0.3
  unit: "1/(r/min)"
  source: "chosen: the conversion of the thesis' units (fig. 3.11: the PI's control signal is 'converted
    into throttle opening fraction', the conversion not printed): the PI's error is the speed error in
    r/min x 0.3, so that the throttle is 0.006 per r/min (P) and 0.003 per r/min s (I). Read as
    throttle fraction per r/min (x 1), the loop (1500 Nm of throttle authority on J_eng ~2.5 kg m^2)
    crosses over at ~115 rad/s, beyond what 1-2 frames of 10 ms CAN delay (~25 ms) allow: it
    limit-cycled 0 <-> 72 % every 60 ms. x 0.3 crosses over at ~34 rad/s (phase margin ~40 deg at 25 ms);
    x pi/30 (rad/s, ~12 rad/s) is stable too but lets the engine speed lag its demand so far that the
    speed loop rings after the step (throttle 46 % peak-to-peak at 15-20 s vs 13 %; 4 % vs 4.5 % in
    16-20 s). tests/test_tractor_closed_loop.py"
crank_speed_rpm:
  value: 700.0
  unit: "r/min"
  source: "chosen: the motor's speed demand while it starts the engine is -4 x 700 r/min at the rotor (gear A
    1:4), 100 r/min above the 600 r/min start speed"
crank_timeout_s:
  value: 3.0
  unit: "s"
  source: "chosen: an engine that does not fire within 3 s of cranking ..."
crank_retry_s:
  value: 2.0
  unit: "s"
  source: "chosen: ... is left for 2 s, then cranked again (a starter's duty cycle)"
# --- motor (sec. 3.1.4) and generator (sec. 3.1.5) --------------------------------------------------
motor_kp:
  value: 500.0
  unit: "V/V"
  source: "seed 004 sec. 4: Control Mot Kp = 500 (error r/min x 100/6500 in V, control signal V, sec. 3.1.4)"
motor_ki:
  value: 300.0
  unit: "V/(V s)"
  source: "seed 004 sec. 4: Control Mot Ki = 300"
motor_max_speed_rpm:
  value: 6500.0
  unit: "r/min"
  source: "seed 004 sec. 3.1.4: the max motor speed is limited to 6500 rpm"
generator_kp:
  value: 10.0
  unit: "V/V"
  source: "seed 004 sec. 4: Control Gen Kp = 10 (error r/min x 100/10000 in V: V_wref 100 V = 10000 r/min,
    fig.
    3.9)"
generator_ki:
  value: 3.0
  unit: "V/(V s)"
  source: "seed 004 sec. 4: Control Gen Ki = 3"
generator_enable_engine_rpm:
  value: 800.0
  unit: "r/min"
  source: "seed 004 sec. 3.1.5: the generator controller acts only while the engine runs above 800 rpm (idle)"
generator_engine_speed_rpm:
  value: 800.0
  unit: "r/min"
  source: "seed 004 sec. 3.1.5: 'Generator RPM demand is calculated, so that engine RPM is controlled to ...
    the
    idle speed': rotor demand 4 x 800 r/min through gear A"
# --- battery charge controller (sec. 3.1.3) -----------------------------------------------------------
charge_gain_v_per_pct:
  value: 20.0
  unit: "V/%"
  source: "chosen: V_c = 20 V/% x (stop SOC - SOC), limited to -100..+100 V (sec. 3.1.3): full charge torque
    from
    5 % below the stop SOC"
charge_power_fraction:
  value: 0.2
  unit: "-"
  source: "seed 004 sec. 3.1.3: a maximum of 20 % power is drawn from the engine (base chosen: the engine's
    full-load power at its present speed, below, as the mechanism's 25 % cap of sec. 3.5)"
cruise_charge_stop_soc_pct:
  value: 80.0
  unit: "%"
  source: "chosen: in Cruise the generator charges up to 80 % SOC (headroom for the motor's recuperation-free
    assist; sec. 3.1.3: none at 100 %)"
park_charge_stop_soc_pct:
  value: 40.0
  unit: "%"
  source: "chosen: ParkCharge charges while SOC < 30 % (sec. 3.1.1) and, once started, up to 40 % (hysteresis;
    the
    thesis gives no upper SOC)"
charge_restart_hysteresis_pct:
  value: 2.0
  unit: "%"
  source: "chosen: Cruise charging stopped at its stop SOC restarts 2 % below it"
cruise_charge_max_accel_demand:
  value: 0.9
  unit: "-"
  source: "chosen: in Cruise the generator charges only while the speed PI asks a <= 0.9 and the converter is
    not locked for power (sec. 3.1.3: the 20 % are drawn 'when low power is required at the wheel')"
engine_full_load_speed_rpm:
  value: [600.0, 800.0, 1000.0, 1200.0, 1500.0, 1900.0, 2100.0, 2250.0, 2350.0]
  unit: "r/min"
  source: "VCU estimate (engine data sheet, fig. 3.18 lug curve): speed breakpoints of the full-load torque
    ..."
engine_full_load_torque_nm:
  value: [760.0, 950.0, 1150.0, 1500.0, 1500.0, 1525.0, 1255.0, 640.0, 0.0]
  unit: "Nm"
  source: "VCU estimate: full-load torque (1525 Nm maximum, sec. 4 b; 275.9 kW at 2100 r/min, Table I), the
    base
    of the 20 % charging cap"
# --- driveline estimate (for the motor's speed demand and the speed plausibility) -----------------------
wheel_radius_m:
  value: 0.5
  unit: "m"
  source: "seed 004 Table II: tire radius 0.5 m"
final_drive_ratio:
  value: 5.9
  unit: "-"
  source: "VCU estimate (axle data sheet): final drive 5.9 (the thesis prints none; the rig's tractor has
    5.9)"
gear_ratios:
  value: [5.0, 0.0, 5.0, 2.5, 1.5, 1.0, 0.5]
  unit: "-"
  source: "seed 004 eq. 3.7: Np(-1, 0, 1, 2, 3, 4, 5)"
lockup_in_cruise:
  value: 0
  unit: "-"
  source: "chosen: the converter stays open in Cruise (1 would lock it): the engine speed demand acts through
    the
    converter's curves; locked, the engine speed is the turbine's and the speed PI could not move it"
lockup_accel_demand_on:
  value: 0.9
  unit: "-"
  source: "chosen: the converter locks for power (sec. 1: 'the lock-up clutch ... engages according to the
    power requirement at wheels') when the speed PI asks a >= 0.95 ...; the open converter of eqs.
    3.2-3.4 passes at most ~62 % (its efficiency peak) and at 1700 r/min only ~500 Nm: 25 km/h up 10 %
    at 44,000 lb needs ~165 kW at the wheels, 20 % ~287 kW (near the engine's 303.5 kW)"
lockup_accel_demand_off:
  value: 0.3
  unit: "-"
  source: "chosen: ... and releases when a falls below 0.3 (hysteresis: locked, a is the torque demand and
    regulates the speed; a locked full-throttle launch overshoots the demand and a dips to ~0.6)"
lockup_delay_s:
  value: 1.0
  unit: "s"
  source: "chosen: ... after a >= 0.95 for 1 s ..."
lockup_max_trend_kmh:
  value: 1.0
  unit: "km/h"
  source: "chosen: ... with the speed no more than 1 km/h above the speed buffer's mean (~0.5 s ago, i.e.
    at most ~0.55 m/s^2): a hill, a load or a heavy tractor's acceleration, not the light step response
    of sec. 4 a (2200 kg, ~2 m/s^2: that one stays on the converter)"
lockup_min_engine_rpm:
  value: 800.0
  unit: "r/min"
  source: "chosen: ... and the turbine (the engine speed once locked) at 800 r/min (idle) or more (7.81 km/h
    in 1st turns it at 1220 r/min: a drawbar load that slows the tractor must still find it lockable)"
lockup_release_engine_rpm:
  value: 650.0
  unit: "r/min"
  source: "chosen: released when the locked engine falls below 650 r/min (above the 590 r/min stop)"
# --- brakes --------------------------------------------------------------------------------------------
park_brake_pct:
  value: 30.0
  unit: "%"
  source: "chosen: the service brakes hold the parked tractor at 30 % (no parking brake on the bus)"
safe_state_brake_pct:
  value: 30.0
  unit: "%"
  source: "chosen: SafeState stops the tractor on the service brakes at 30 % of their maximum force (a
    controlled
    stop, not a lock-up of the wheels), held at standstill"
# --- supervision ---------------------------------------------------------------------------------------
first_timeout_s:
  value: 10.0
  unit: "s"
  source: "chosen: how long after start-up the VCU waits for each input message before a FeedbackTimeout
    (AUTOSAR COM's first timeout); the feedback's own timeout counts only once a message has come, so a
    VCU switched on before the plant or the driver's panel waits for them (a rig process starts in 1-10 s)"
e2e_debounce_s:
  value: 0.05
  unit: "s"
  source: "chosen: a message invalid (E2E, range) for 50 ms (5 frames of 10 ms) without timing out is an
    E2E_Error; the rig's E2E state machine already tolerates single lost or corrupted frames"
max_speed_rate_kmh_per_s:
  value: 60.0
  unit: "km/h/s"
  source: "chosen: a ground-speed change faster than 60 km/h/s (16.7 m/s^2, 1.9 g) between two received values
    is
    beyond physics: traction (mu_r 0.9, Table II) and brakes cannot exceed ~1 g"
speed_frame_period_s:
  value: 0.01
  unit: "s"
  source: "dbc/tractor_hev.dbc: RIG_TractorVehicle every 10 ms (GenMsgCycleTime); the ground-speed rate is
    taken
    over the time since the value last changed, at most two frame periods"
plausibility_tolerance_rpm:
  value: 200.0
  unit: "r/min"
  source: "chosen: the motor's speed may differ from the speed the ground speed gives through the engaged gear
    by
    200 r/min ..."
plausibility_tolerance_frac:
  value: 0.15
  unit: "-"
  source: "chosen: ... plus 15 % (tyre slip, tyre radius under load)"
plausibility_debounce_s:
  value: 0.3
  unit: "s"
  source: "chosen: ... for 0.3 s (a shift, a frame pair out of step) before ImplausibleSpeed"
plausibility_settle_s:
  value: 0.3
  unit: "s"
  source: "chosen: the motor-speed check starts 0.3 s after the motor was coupled to the wheels; both checks
    (also
    the ground-speed rate) are blanked 0.3 s after a gear change (Trans_Gear): the rig's ideal shift is an
    impact that moves the ground speed at once (1-2 upshift at 6 km/h: +1.5 km/h in 10 ms)"
