# ISG of the FHEV (seed 000, Liu et al., section 3): PMSM, eq (6), with its torque-controlled inverter.
#
# What the paper gives: the dq model (6) (its symbols R_0, L_d, L_q, p, Psi_m, J_m, M_f) and the
# published figure: torque step response ~25 ms in simulation, within 30 ms on the bench, torque
# accuracy K = T/T_target above 96 % (section 3.2, figs 3-4). It prints NO machine parameter nor
# the ISG rating (fig 13 "ISG motor characteristics" is a plot without values), so every machine
# value below is "chosen", for a P2 full-hybrid ISG between engine and DCT of the paper's class
# (for example the Hyundai/Kia TMED P2 motors, roughly 30-38 kW and 170-205 Nm).
#
# Rating (the envelope, shape borrowed from seed 004's motor table: flat to a corner speed, then
# ~constant power, zero by 6500 r/min):
#   180 Nm to 2000 r/min, then constant power 180 x 2000 x pi/30 = 37.7 kW, from 6000 r/min a
#   linear fade to 0 at 6500 r/min (the engine it cranks and follows red-lines near 6000 r/min).
#   At 1000/2000/3000/4000/5000/6000/6500 r/min: 180/180/120/90/72/60/0 Nm.
# Machine, sized so the envelope is the binding limit at the nominal 300 V DC link:
#   MTPA at i_max = 280 A gives 188.7 Nm (i_d = -154.2 A, i_q = 233.7 A; 44 % of it is reluctance
#   torque, from L_d < L_q with i_d < 0); with the steady-state voltage budget 0.92 x 300/sqrt(3) - R i_max =
#   154.9 V that point is reachable up to 2374 r/min (> 2000 r/min base speed), and field
#   weakening keeps 100 Nm at 6000 r/min (> 60 Nm rated). With a weak DC link the voltage limit
#   binds first: at 200 V, 173 Nm at 2000 r/min. Characteristic current psi_m / L_d = 281 A >= i_max:
#   no MTPV region inside the current limit (checked by pack() and in the test).
#   Electrical time constants L_d/R = 17 ms, L_q/R = 41 ms; copper loss at i_max 1.9 kW.
#
# Inverter: the paper's ISG uses direct torque control (DTC). Its inner torque/flux loop settles in
# 1-2 ms, like the current loops here (90 % of a current step in 0.7 ms), so the ~25 ms the
# paper reports is the torque command path, not the machine. The paper does not say which part;
# we model it as a first-order torque-reference filter in the inverter, the same structure as
# seed 004's servomotor ("the output torque is assumed to track the torque reference demand Tr
# with time constant Tc", Tc = 0.02 x 2/1.5 = 26.7 ms), with tau chosen so the response time,
# defined as the time from the step command to 90 % of the step (t90), is 25 ms:
#   t90 = 2.303 tau (current loop and 10 kHz reference sampling add < 0.1 ms) -> tau = 10.9 ms;
#   tests/test_fhev_isg.py measures 25.1 ms, below and above base speed, up and down steps.
# The DTC switching itself (hysteresis, voltage vectors, torque ripple) is replaced by its average:
# the mean torque follows the reference through MTPA/field-weakening current references, which
# is what DTC with an MTPA flux reference converges to; a 10 ms CAN VCU does not see the ripple.
#
# Losses: copper (R) in the model; iron losses not modelled; mechanical loss M_f of eq (6) as a
# viscous term (in free speed mode, and in shaft_torque_nm). Inverter ideal (seed 001 sec. 2.2.2).
pole_pairs:
  value: 4
  unit: "-"
  source: "chosen: 8-pole interior PM rotor, usual for hybrid ISGs (seed 000 eq 6 symbol p, value not printed)"
stator_resistance_ohm:
  value: 0.016
  unit: "ohm"
  source: "chosen: copper loss 3/2 R i_max^2 = 1.9 kW at 280 A, ~5 % of the 37.7 kW rating (seed 000 eq 6 symbol R_0, value not printed)"
d_inductance_h:
  value: 0.27e-3
  unit: "H"
  source: "chosen: with magnet_flux_wb gives psi_m/L_d = 281 A >= i_max (field weakening to top speed, no MTPV) (seed 000 eq 6 symbol L_d)"
q_inductance_h:
  value: 0.65e-3
  unit: "H"
  source: "chosen: saliency L_q/L_d = 2.4, typical interior PM ISG; L_d < L_q makes the reluctance term of eq 6 add torque with i_d < 0 (seed 000 eq 6 symbol L_q)"
magnet_flux_wb:
  value: 0.076
  unit: "Wb"
  source: "chosen: 188.7 Nm MTPA at 280 A with p = 4; back-EMF 0.076 x 4 x 2000 x pi/30 = 64 V peak at base speed (seed 000 eq 6 symbol Psi_m)"
rotor_inertia_kgm2:
  value: 0.05
  unit: "kg m^2"
  source: "chosen: rotor of a ~38 kW, 180 Nm ISG (seed 004's 400 Nm motor: 0.2); used in speed_mode free only (seed 000 eq 6 symbol J_m)"
friction_viscous_nm_s_per_rad:
  value: 0.003
  unit: "N m s/rad"
  source: "chosen: M_f = b w_m, ~1 N m (300 W) at 3000 r/min for bearings and windage (seed 000 eq 6 symbol M_f, value not printed)"
current_max_a:
  value: 280.0
  unit: "A (peak phase, = |i_dq|)"
  source: "chosen: inverter current limit; MTPA at 280 A gives 188.7 Nm, 5 % above the 180 Nm rating"
dc_voltage_nominal_v:
  value: 300.0
  unit: "V"
  source: "chosen: high-voltage battery of a full hybrid (270-300 V class); default of the dc_voltage_v input"
voltage_margin:
  value: 0.92
  unit: "-"
  source: "chosen: the reference generator plans steady-state points within 0.92 u_dc/sqrt(3) - R i_max, keeping 8 % modulation headroom for the current loops' transients"
current_loop_bandwidth_rad_s:
  value: 2500.0
  unit: "rad/s"
  source: "chosen: K_p = w_c L; with current_loop_integral_rad_s the closed-loop poles are -690 and -1810 rad/s, 90 % of a current step in 0.7 ms (the ~1 ms of a bare current loop); x substep_s = 0.05"
current_loop_integral_rad_s:
  value: 500.0
  unit: "rad/s"
  source: "chosen: K_i = w_i K_p (PI zero at 500 rad/s). Not the pole-zero cancellation K_i = w_c R: that leaves the plant pole R/L (17-41 ms) in the disturbance path, so after a voltage saturation the torque would creep back over ~0.1 s; here every mode decays in < 1.5 ms. Current overshoot 12 % to a reference step, none seen through the 10.9 ms reference filter"
antiwindup_gain_per_s:
  value: 2500.0
  unit: "1/s"
  source: "chosen: back-calculation gain = current-loop bandwidth (tracking time 0.4 ms)"
torque_filter_tau_s:
  value: 0.0109
  unit: "s"
  source: "chosen: matches the 25 ms torque response of seed 000 sec. 3.2 fig 3, as t90 = 2.303 tau = 25.1 ms (command to 90 % of the step); same mechanism as seed 004's torque time constant Tc"
peak_torque_nm:
  value: 180.0
  unit: "Nm"
  source: "chosen: ISG rating, seed 000 prints none (fig 13 without values); P2 full-hybrid ISG class 170-205 Nm"
base_speed_rpm:
  value: 2000.0
  unit: "r/min"
  source: "chosen: corner speed of the rating; constant power 37.7 kW above it (envelope shape from seed 004 motor table)"
fade_start_rpm:
  value: 6000.0
  unit: "r/min"
  source: "chosen: like seed 004's table (6000 r/min 70 Nm -> 6500 r/min 0), torque fades linearly from here"
max_speed_rpm:
  value: 6500.0
  unit: "r/min"
  source: "seed 004 motor table (torque 0 at 6500 r/min, motor speed limit 6500 rpm sec. 3.1.4); within the DBC's +-8000 rpm"
speed_mode:
  value: imposed
  unit: "-"
  source: "chosen: 'imposed' takes speed_rpm from the driveline (coupled use); 'free' integrates eq 6's mechanical part for stand-alone tests"
initial_speed_rpm:
  value: 0.0
  unit: "r/min"
  source: "chosen: rotor at rest at reset (speed_mode free)"
reference_period_s:
  value: 1.0e-4
  unit: "s"
  source: "chosen: the inverter's reference task (torque limit, MTPA / field weakening) runs once per 10 kHz PWM period, a usual automotive inverter rate; the 0.1 ms hold is 1/250 of the 25 ms response"
substep_s:
  value: 2.0e-5
  unit: "s"
  source: "chosen: ODE3 substep; fastest modes w_c = 2500 rad/s and w_e <= 2720 rad/s at 6500 r/min give h|lambda| <= 0.055, far inside ODE3's 2.51"
