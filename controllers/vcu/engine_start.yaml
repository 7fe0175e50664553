# VCU calibration of the coordinated engine start (seed 000 section 5.2, eqs 16-20).
# The seed prints the strategy, the ignition speed (800 r/min) and the lock slip (50 r/min); the
# rest is the VCU's calibration. Plant data below (inertias, clutch, valve, engine map) are the
# VCU's OWN estimates of the powertrain, as a VCU calibrator gets them (component data sheets,
# bench measurements); the VCU never reads the plant's files.
#
# --- inertias (eqs 16-20) ---------------------------------------------------------------------
j_driven_kgm2:
  value: 0.08
  unit: "kg m^2"
  source: "seed 000 eq 16 J_driven; VCU estimate (ISG supplier data): ISG rotor + clutch hub + DCT input shafts at the clutch driven plate"
j_driving_kgm2:
  value: 0.18
  unit: "kg m^2"
  source: "seed 000 eq 18 J_driving; VCU estimate (engine data sheet): crankshaft + dual-mass flywheel + clutch drum at the clutch driving plate"
# --- clutch: the VCU's estimate of the plant, for T_c0 from the measured pressure ---------------
clutch_piston_area_cm2:
  value: 20.0
  unit: "cm^2"
  source: "VCU estimate (clutch drawing): annular piston area A_p; T_c0 = mu n_f r_m (A_p p_c - K_p (x_p + x_p0)) once the plates touch (seed 000 eq 10 force balance, seed 001 eq 91)"
clutch_return_spring_n_per_mm:
  value: 30.0
  unit: "N/mm"
  source: "VCU estimate (clutch drawing): return spring rate K_p"
clutch_return_spring_preload_mm:
  value: 8.0
  unit: "mm"
  source: "VCU estimate (clutch drawing): return spring preload x_p0 (kiss-point pressure K_p (delta + x_p0) / A_p = 1.35 bar)"
clutch_free_travel_mm:
  value: 1.0
  unit: "mm"
  source: "VCU estimate (end-of-line kiss-point learning): piston travel before the plates touch (seed 000 sec. 4.2 free travel)"
clutch_outer_radius_mm:
  value: 80.0
  unit: "mm"
  source: "VCU estimate (clutch drawing): friction ring outer radius"
clutch_inner_radius_mm:
  value: 62.0
  unit: "mm"
  source: "VCU estimate (clutch drawing): friction ring inner radius; mean radius (2/3)(r_o^3 - r_i^3)/(r_o^2 - r_i^2) = 71.4 mm"
clutch_mu_dynamic:
  value: 0.11
  unit: "-"
  source: "VCU estimate (lining supplier): slipping friction coefficient of paper lining in ATF"
clutch_friction_surfaces:
  value: 8
  unit: "-"
  source: "VCU estimate (clutch drawing): four lined plates, two faces each"
contact_margin_mm:
  value: 0.02
  unit: "mm"
  source: "chosen: the plates count as touching from free travel - 0.02 mm (20 resolution steps of Clutch_PistonPosition)"
# --- HSV and clutch pressure loop -----------------------------------------------------------
hsv_flow_area_mm2:
  value: 1.16
  unit: "mm^2"
  source: "VCU estimate (HSV data sheet: 4.8 L/min at 20 bar across one port, oil 850 kg/m^3): C_d A_d of seed 000 eq 9, used to command the approach flow of the fill"
oil_density_kg_m3:
  value: 850.0
  unit: "kg/m^3"
  source: "VCU estimate: ATF at operating temperature (rho of seed 000 eq 9)"
pressure_filter_samples:
  value: 4
  unit: "samples"
  source: "chosen: the measured pressure is averaged over 4 frames of HSV_ClutchFeedback (5 ms) = one 20 ms PWM period of the 50 Hz HSV driver: a notch on the switching ripple"
pressure_kp:
  value: 0.5
  unit: "bar/bar"
  source: "chosen: pressure PI around the eq 9 inverse feed-forward (which linearises the valve, loop gain ~1 per bar); 0.5 keeps the loop stable with the ~20 ms of CAN, PWM averaging and valve delay"
pressure_ti_s:
  value: 0.08
  unit: "s"
  source: "chosen: integral time of the pressure PI, ~4x the loop's ~20 ms delay (frame age, 20 ms average, valve lag): removes the feed-forward's leakage offset without overshooting at the end of a torque ramp (0.04 s overshot by 0.9 bar = 11 Nm)"
pressure_integral_max_bar:
  value: 3.0
  unit: "bar"
  source: "chosen: clamp of the PI integral (feed-forward errors are < 1 bar)"
fast_fill_duty_pct:
  value: 100.0
  unit: "%"
  source: "chosen: fast fill of the free travel at full duty (seed 000 sec. 4.2 phase 1: the free travel is taken up as fast as possible)"
fill_target_beyond_mm:
  value: 0.05
  unit: "mm"
  source: "chosen: the fill servo aims 0.05 mm past the free travel, so it always ends in contact"
fill_time_constant_s:
  value: 0.025
  unit: "s"
  source: "chosen: fill servo v_ref = (x_target - x_pred) / 0.025 s, saturated at fast_fill_duty_pct (the fast fill); with the 20 ms prediction the piston decelerates onto the plates without overshoot"
fill_prediction_s:
  value: 0.02
  unit: "s"
  source: "chosen: the servo acts on the displacement predicted 20 ms ahead: frame age ~2.5 ms + command cycle 5 ms + the HSV driver's duty latch (half of its 20 ms PWM period on average) + valve response ~3 ms"
approach_speed_mm_per_s:
  value: 1.0
  unit: "mm/s"
  source: "chosen: minimum piston speed of the kiss-point approach; once the plates touch, the pack compliance (VCU estimate A_p^2 / k_pack = 5e-13 m^3/Pa, pack 8 kN/mm) turns a piston speed v into a pressure rise A_p v / C = 39 bar/s per mm/s, i.e. ~480 Nm/s of clutch torque at 1 mm/s: the same as the torque ramp that follows"
fill_timeout_s:
  value: 0.4
  unit: "s"
  source: "chosen: the plates must touch within 0.4 s of the request (about 4x the 0.11 s fill of seed 000 Fig 8), else ClutchFault"
lock_pressure_bar:
  value: 20.0
  unit: "bar"
  source: "chosen: locked clutch at the supply pressure (full duty): static capacity ~275 Nm, 2.6x the engine's maximum torque"
lock_pressure_rate_bar_per_s:
  value: 150.0
  unit: "bar/s"
  source: "chosen: seed 000 phase 5 'the clutch engages as quickly as possible' once locked; locked, the pressure only raises the capacity (no torque step)"
duty_rate_pct_per_s:
  value: 10000.0
  unit: "%/s"
  source: "chosen: HSV duty slew limit, 50 % per 5 ms command (the fast fill reaches full duty in two commands)"
# --- start strategy ---------------------------------------------------------------------------
engine_turning_rpm:
  value: 20.0
  unit: "r/min"
  source: "chosen: the crankshaft broke away (phase 2 -> 3) once Eng_Speed exceeds 20 r/min (80 resolution steps)"
ignition_speed_rpm:
  value: 800.0
  unit: "r/min"
  source: "seed 000 sec. 5.2 phase 4: ignition at 800 r/min"
cranking_clutch_torque_nm:
  value: 75.0
  unit: "Nm"
  source: "chosen: cranking clutch torque; minus the engine drag (12-24 Nm up to 800 r/min) it accelerates J_driving 0.18 kg m^2 at ~300 rad/s^2, 0 -> 800 r/min in ~0.3 s (seed 000 Fig 11: 6.15 -> 6.41 s); it also bounds the clutch torque of the synchronisation"
clutch_torque_ramp_nm_per_s:
  value: 500.0
  unit: "Nm/s"
  source: "chosen: clutch torque ramp to the cranking torque; the ISG compensates it with ~35 ms of CAN and inverter delay, so the uncompensated torque grows at most ~500 Nm/s x the residual delay; 1 Nm at the driven plate is 0.015 m/s^2 in 2nd gear"
sync_rate_margin:
  value: 0.8
  unit: "-"
  source: "chosen: after ignition the slip s closes at c(s) = sqrt(c_end^2 + 2 rho s), the fastest rate from which the clutch torque, slewing at 0.8 x sync_clutch_torque_rate_nm_per_s, can still bring the closing rate down to c_end = lock_closing_accel_radps2 at s = 0 (rho = 0.8 x rate / J_driving); the 20 % margin absorbs the engine's own torque changes"
sync_clutch_torque_min_nm:
  value: 5.0
  unit: "Nm"
  source: "chosen: the clutch keeps at least 5 Nm while synchronising (0.4 bar above the kiss point: the plates stay in contact through the pressure loop's undershoot)"
sync_clutch_torque_rate_nm_per_s:
  value: 500.0
  unit: "Nm/s"
  source: "chosen: slew limit of the clutch torque after ignition, the same as the ramp up (clutch_torque_ramp_nm_per_s): the ISG compensates it"
lock_slip_rpm:
  value: 50.0
  unit: "r/min"
  source: "seed 000 sec. 5.2 phase 5: lock when the clutch slip is below 50 r/min (calibratable)"
lock_closing_accel_radps2:
  value: 30.0
  unit: "rad/s^2"
  source: "chosen: closing rate c_end of the slip at synchronism; the lock then puts a torque step J_driving x 30 = 5.4 Nm on the driveline (~3 m/s^3 through the 10 Hz jerk filter in 2nd gear). Seed 000 phase 5 'engages as quickly as possible' below 50 r/min: the braking-distance law closes the last 50 r/min in ~60 ms"
locked_slip_rpm:
  value: 2.0
  unit: "r/min"
  source: "chosen: lock detected when |ISG_SpeedActual - Eng_Speed| <= 2 r/min (4 steps of 0.5 r/min) ..."
locked_confirm_samples:
  value: 2
  unit: "frames"
  source: "chosen: ... in 2 consecutive frames (20 ms)"
lock_anticipation_s:
  value: 0.0
  unit: "s"
  source: "chosen: 0 = the ISG switches to eq 20 when the lock is detected; > 0 switches that long before the predicted lock (slip / closing rate)"
locked_slip_fault_rpm:
  value: 100.0
  unit: "r/min"
  source: "chosen: a locked clutch slipping more than 100 r/min is a ClutchFault"
clutch_torque_engine_side_weight:
  value: 0.0
  unit: "-"
  source: "chosen: 0 = T_c0 from the measured pressure (leads); 1 = eq 18 as printed, T_ef + J_driving dw_e from Eng_Torque and the Eng_Speed derivative (lags by the derivative filter)"
# --- engine -----------------------------------------------------------------------------------
sync_engine_torque_nm:
  value: 3.0
  unit: "Nm"
  source: "chosen: engine torque target from ignition to lock: the engine fires and runs itself while the clutch (fast) rather than the throttle (slow, 0.28 s) synchronises it; kept below J_driving x lock_closing_accel_radps2 (5.4 Nm) so the clutch pulls the engine up to the ISG speed instead of having to hold it back"
engine_takeover_rate_nm_per_s:
  value: 230.0
  unit: "Nm/s"
  source: "chosen: ramp of the engine torque target after the lock (eq 20 hand-over) at the rate the engine can follow: 0 -> 64 Nm in 0.28 s (seed 000 sec. 2.2) is ~230 Nm/s, so Eng_Torque tracks the ramp and the ISG's share falls smoothly"
engine_map_speeds_rpm:
  value: [800, 1200, 1500, 2000, 2500, 3000]
  unit: "r/min"
  source: "calibration: speed breakpoints of the steady-state engine torque map (engine dyno)"
engine_map_throttles_deg:
  value: [0, 2, 4, 6, 8, 10, 12, 15, 20, 25, 30, 40, 60, 90]
  unit: "deg"
  source: "calibration: throttle breakpoints of the torque map"
engine_map_torque_nm:
  value:
    - [-19.3, -17.0, -9.7, 3.3, 22.9, 46.8, 65.1, 80.8, 90.6, 93.7, 94.8, 95.3, 95.7, 95.9]
    - [-22.0, -20.4, -15.4, -6.7, 6.3, 24.2, 45.4, 70.1, 89.5, 96.4, 99.1, 100.7, 101.3, 101.6]
    - [-23.7, -22.3, -18.3, -11.3, -0.8, 13.4, 31.7, 59.4, 85.7, 96.0, 100.3, 103.2, 103.9, 104.3]
    - [-26.2, -25.2, -22.2, -16.9, -9.1, 1.5, 15.1, 40.8, 75.2, 91.7, 98.9, 104.1, 105.8, 106.2]
    - [-28.9, -28.1, -25.6, -21.4, -15.2, -6.9, 3.8, 24.4, 61.7, 83.6, 94.2, 102.0, 105.0, 105.6]
    - [-31.7, -31.1, -29.0, -25.5, -20.5, -13.7, -5.0, 11.7, 47.2, 73.0, 86.7, 97.5, 102.0, 102.7]
  unit: "Nm"
  source: "calibration: steady-state engine torque T_e(n, alpha) (seed 000 Fig 12 form) measured on the rig's engine dyno: the engine model alone at imposed speed, 3 s settling per point, spark 25 deg, lambda 1; used as the throttle feed-forward (the PI on Eng_Torque removes its error)"
throttle_kp_deg_per_nm:
  value: 0.15
  unit: "deg/Nm"
  source: "chosen: PI on Eng_Torque around the map feed-forward; the map slope is 4-10 Nm/deg at part load, so the proportional loop gain is 0.6-1.5"
throttle_ti_s:
  value: 0.15
  unit: "s"
  source: "chosen: integral time, about half the engine's torque response (0.28 s, seed 000 sec. 2.2)"
throttle_integral_band_nm:
  value: 10.0
  unit: "Nm"
  source: "chosen: the throttle PI integrates only while |T_e,target - Eng_Torque| <= 10 Nm (conditional integration: no wind-up while the engine's 0.28 s torque response catches up with the hand-over ramp)"
cranking_throttle_deg:
  value: 2.0
  unit: "deg"
  source: "chosen: throttle while cranking; nearly closed keeps the manifold at vacuum, so the first firings at 800 r/min do not overshoot the small synchronisation torque"
throttle_rate_deg_per_s:
  value: 200.0
  unit: "deg/s"
  source: "chosen: throttle request slew limit (electronic throttle body: 90 deg in ~0.1 s is its own limit)"
handover_tolerance_nm:
  value: 3.0
  unit: "Nm"
  source: "chosen: end of the transition: ISG target within 3 Nm of 0 (5 % of the 60 Nm demand) and engine torque within 3 Nm of its target ..."
handover_hold_s:
  value: 0.03
  unit: "s"
  source: "chosen: ... held for 30 ms (3 ECM_Engine frames)"
# --- ISG --------------------------------------------------------------------------------------
isg_torque_rate_nm_per_s:
  value: 2000.0
  unit: "Nm/s"
  source: "chosen: ISG torque request slew limit; well above the compensation's needs (< 1000 Nm/s), stops command steps"
torque_lead_s:
  value: 0.03
  unit: "s"
  source: "chosen: lead on the measured clutch and engine torques in the ISG target (T + lead dT/dt) over the delays between a torque change and the ISG's answer: ISG torque lag ~11 ms (t90 25 ms, seed 000 sec. 3.2), VCU_ISGCmd cycle and frame ages ~10 ms, the 20 ms pressure average 7.5 ms"
# --- signal processing -------------------------------------------------------------------------
piston_filter_alpha:
  value: 0.6
  unit: "-"
  source: "chosen: alpha-beta tracker of Clutch_PistonPosition (5 ms frames), value gain"
piston_filter_beta:
  value: 0.3
  unit: "-"
  source: "chosen: rate gain: the piston speed for the fill servo's prediction"
speed_filter_alpha:
  value: 0.5
  unit: "-"
  source: "chosen: alpha-beta tracker of ISG_SpeedActual (0.5 r/min) and Eng_Speed (0.25 r/min) at their 10 ms frames, value gain"
speed_filter_beta:
  value: 0.15
  unit: "-"
  source: "chosen: rate gain of the tracker (bandwidth ~6 Hz): the 0.5 r/min quantisation gives < 1 rad/s^2 of derivative noise, < 0.1 Nm through J_driven"
torque_filter_alpha:
  value: 0.6
  unit: "-"
  source: "chosen: alpha-beta tracker of Eng_Torque (10 ms) and of the clutch torque estimate (5 ms), value gain"
torque_filter_beta:
  value: 0.25
  unit: "-"
  source: "chosen: rate gain of the torque tracker, for the torque_lead_s term"
# --- supervision ------------------------------------------------------------------------------
start_timeout_s:
  value: 3.0
  unit: "s"
  source: "chosen: a start not finished within 3 s of the request aborts (StartTimeout); 2.4 x the seed's simulated 1.26 s, 1.4 x its bench 2.1 s"
e2e_error_debounce_s:
  value: 0.015
  unit: "s"
  source: "chosen: a message the start depends on that fails its E2E check (CRC, sequence) for 15 ms aborts (E2E_Error): one bad frame of a 10 ms message (invalid for ~10 ms, its last good values held) is tolerated, two in a row are not; timeouts are debounced by the rig's RX timeout (3 cycles)"
ignition_timeout_s:
  value: 0.5
  unit: "s"
  source: "chosen: the engine must report Running within 0.5 s of ignition, else IgnitionFailed (the seed's engine builds 64 Nm in 0.28 s)"
release_done_bar:
  value: 0.5
  unit: "bar"
  source: "chosen: after an abort the clutch counts as released below 0.5 bar ..."
release_done_mm:
  value: 0.05
  unit: "mm"
  source: "chosen: ... with the piston back within 0.05 mm of its rest"
