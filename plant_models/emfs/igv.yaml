# IGV servo subsystem of the AGT-1500 EMFS (seed 003 sections III.A, IV.A, VI.A; Figs 5-11, 20-22):
# proportional solenoid (eqs 1-6) + servo-proportional valve with hydraulic amplifier (eqs 7-28) +
# servo actuator (eqs 29-34). Seed 003 prints the equations but no parameter values except
# C_d = C_c = 0.611 (eq 20), the 9 bar supply (III.A), the ODE3 step of 1e-5 s (IV.B) and the null
# voltages (VI). Everything else is chosen for a small low-pressure fuel-operated servo valve and
# written here with its reason. The solenoid and valve entries are identical in pts.yaml (seed 003
# III.B / IV.B: the two subsystems differ in the actuator only); tests/test_emfs_servo.py checks that.
# The core spring preload x_c0 is not an entry: plant_models/emfs/servo.py calibrates it from
# null_voltage_v (the valve's null adjustment), see its docstring.
#
# Derived at 9 bar (plant_models.emfs.servo.null_point, printed by the tests):
#   null: P_v = 4.36 bar (P_1 A_r / (A_s + A_2)), nozzle gap 0.041 mm, pilot flow 0.15 L/min,
#   quiescent supply flow 0.25 L/min, spool -0.009 mm, spring preload x_c0 1.876 mm (PTS: 0.961 mm);
#   spool follow-up bandwidth K_q / A_s ~ 2500 rad/s; core travel 0.417 mm per volt (k_si / (R k_c));
#   spool 0.8 mm (full port opening) ~ 1.9 V from the null.

# --- proportional solenoid, eqs (1)-(6) ---
null_voltage_v:
  value: 5.5
  unit: V
  source: "seed 003 VI.A.1 (Fig 20): IGV null voltage, measured on the test rig; calibrates the core spring preload x_c0"
max_voltage_v:
  value: 12.0
  unit: V
  source: "seed 003 V.A: the solenoids are driven from the rig's 12 V supply (power supply 2 x 12 V); DBC range 0..12 V"
coil_resistance_ohm:
  value: 12.0
  unit: ohm
  source: "chosen: R of eq 2; 1 A at 12 V, usual for 12 V proportional solenoids (8-20 ohm)"
coil_inductance_mh:
  value: 30.0
  unit: mH
  source: "chosen: L of eq 2, constant (dL/dx neglected for |x| < 1 mm, eq 1 -> 2); L/R = 2.5 ms"
force_gain_n_per_a:
  value: 4.0
  unit: N/A
  source: "chosen: k_si of eq 3; small proportional solenoid, 4 N at 1 A"
core_mass_g:
  value: 30.0
  unit: g
  source: "chosen: m_c of eq 4, plunger core and push pin"
core_spring_n_per_mm:
  value: 0.8
  unit: N/mm
  source: "chosen: k_c of eq 4; with k_si / R it sets the core travel per volt, 0.417 mm/V, so the spool stroke of +-0.8 mm spans +-1.9 V about the null"
core_damping_ns_per_m:
  value: 5.0
  unit: N s/m
  source: "chosen: f_c of eq 4, oil-filled armature chamber"
core_jet_diameter_mm:
  value: 1.2
  unit: mm
  source: "chosen: d_sc of eq 5, core face under the nozzle jet (slightly larger than the 1 mm nozzle)"
core_seat_stiffness_n_per_mm:
  value: 2.0e+4
  unit: N/mm
  source: "chosen: k_seat of eq 6; stiff steel contact, core-seat natural frequency 4 kHz (h omega = 0.26 at 1e-5 s)"
core_seat_damping_ns_per_m:
  value: 100.0
  unit: N s/m
  source: "chosen: f_seat of eq 6, damping ratio 0.06 of the seat contact (plastic oil-film impact)"

# --- servo-proportional valve and hydraulic amplifier, eqs (7)-(28) ---
discharge_coefficient:
  value: 0.611
  unit: "-"
  source: "seed 003 eq 20: C_d = C_c = pi / (pi + 2) = 0.611, all orifices (eqs 7, 15-19)"
contraction_coefficient:
  value: 0.611
  unit: "-"
  source: "seed 003 eq 20: C_c of the jet reaction force, eq 14"
fuel_density_kg_m3:
  value: 830.0
  unit: kg/m^3
  source: "chosen: rho of eqs 7, 14-19; diesel / JP-8 fuel at 20-40 C (the rig pumps diesel fuel, III.A)"
bulk_modulus_mpa:
  value: 800.0
  unit: MPa
  source: "chosen: B of eqs 10, 27, 29, 30; effective value for fuel (1.4-1.6 GPa pure) with ~0.5 % entrained air at 9 bar and hose compliance"
laminar_dp_bar:
  value: 0.4
  unit: bar
  source: "chosen: below 0.4 bar the orifice law turns from the square root to a cubic with the same value and slope at 0.4 bar, so the kernel is smooth at dp = 0 (exact turbulent law above); sized for ODE3 at 1e-5 s: the stiffest node (V_x with an open port and the throttle at dp -> 0, actuator on a stop) has |h lambda| = 2.1 against the stability limit 2.5"
inlet_orifice_diameter_mm:
  value: 0.4
  unit: mm
  source: "chosen: d_1 of eq 8, amplifier inlet orifice; pilot flow 0.15 L/min at 9 bar"
nozzle_diameter_mm:
  value: 1.0
  unit: mm
  source: "chosen: d_n, amplifier nozzle: curtain area pi d_n gap (eq 7, A_n), nozzle bore area A_2 = pi/4 d_n^2 (eq 12); null gap d_1^2 / (4 d_n) = 0.04 mm"
initial_gap_mm:
  value: -1.0
  unit: mm
  source: "chosen: x_i of eq 9, gap with the core on its seat and the spool centred; negative: the core seat lies 1 mm behind the centred nozzle, so below the spool's lower stop the core lands on the nozzle (F_Gap) 0.2 mm before its seat and the nozzle closes (spool held on its retract stop)"
spool_diameter_mm:
  value: 6.0
  unit: mm
  source: "chosen: D_s of eqs 11 and 21"
amplifier_bore_diameter_mm:
  value: 2.0
  unit: mm
  source: "chosen: D_a of eq 11, A_s = pi/4 (D_s^2 - D_a^2) = 25.1 mm^2"
rear_cap_diameter_mm:
  value: 4.0
  unit: mm
  source: "chosen: rear cap A_r of eq 12 (12.6 mm^2) about half of A_s + A_2, so the spool balances at P_v = 0.485 P_1"
amplifier_volume_cm3:
  value: 1.0
  unit: cm^3
  source: "chosen: V_0 of eq 10, amplifier chamber and spool bore; keeps the follow-up stable (B K_c A_s / V_0 = 1.8 K_q) and the chamber inside ODE3's stability limit at dp -> 0"
spool_mass_g:
  value: 4.0
  unit: g
  source: "chosen: m_s of eq 12, 6 mm steel spool 18 mm long"
spool_damping_ns_per_m:
  value: 2.0
  unit: N s/m
  source: "chosen: f_s of eq 12, viscous friction in the 2 um clearance (mu pi D L / c ~ 0.5) plus flow damping"
spool_stop_mm:
  value: 0.8
  unit: mm
  source: "chosen: x_smax = -x_smin of eq 13; the ports (r_p 0.4 mm) are fully open at the stop"
spool_stop_stiffness_n_per_mm:
  value: 2.0e+4
  unit: N/mm
  source: "chosen: k_seat of eq 13; 23 N of amplifier force penetrates 1.2 um, stop frequency 11 kHz (h omega = 0.7)"
spool_stop_damping_ns_per_m:
  value: 150.0
  unit: N s/m
  source: "chosen: f_seat of eq 13, damping ratio 0.27 of the stop contact"
nozzle_contact_stiffness_n_per_mm:
  value: 2.0e+4
  unit: N/mm
  source: "chosen: stiffness of F_Gap (eqs 4, 12), core face on the nozzle rim"
nozzle_contact_damping_ns_per_m:
  value: 100.0
  unit: N s/m
  source: "chosen: damping of F_Gap"
port_radius_mm:
  value: 0.4
  unit: mm
  source: "chosen: r_p of eq 25, 0.8 mm drilled ports"
ports_per_outlet:
  value: 4
  unit: "-"
  source: "seed 003 eq 23: A_xs = 4 A_xs_p"
radial_clearance_um:
  value: 2.0
  unit: um
  source: "chosen: c of eq 21, spool-sleeve radial clearance; A_rc = pi (D_s + c) c = 0.038 mm^2 on every port"
throttle_diameter_mm:
  value: 1.4
  unit: mm
  source: "chosen: d_th of eq 26, short-tube throttle in the outlet to the cap side (C_d as eq 19)"
outlet_volume_cm3:
  value: 3.0
  unit: cm^3
  source: "chosen: V_x of eq 27, valve outlet gallery and passage to the throttle"
min_pressure_bar:
  value: -0.9
  unit: bar
  source: "chosen: cavitation / air release limit of every pressure (gauge; 0.1 bar absolute)"

# --- servo actuator, eqs (29)-(34) ---
bore_diameter_mm:
  value: 32.0
  unit: mm
  source: "chosen: D_A of eq 31 (IGV); A_A = 8.0 cm^2, 720 N at 9 bar"
rod_diameter_mm:
  value: 12.0
  unit: mm
  source: "chosen: D_B of eq 32 (IGV); A_B = 6.9 cm^2"
stroke_mm:
  value: 60.0
  unit: mm
  source: "chosen: Y_max of eq 34 (IGV), as dbc/agt1500_emfs.dbc IGV_Position (0-60 mm)"
cap_dead_volume_cm3:
  value: 4.0
  unit: cm^3
  source: "chosen: V_A of eq 30, cap-side volume at Y = 0 (end clearance and line)"
rod_dead_volume_cm3:
  value: 4.0
  unit: cm^3
  source: "chosen: rod-side volume at full stroke; V_B of eq 29 = this + A_B Y_max"
piston_mass_kg:
  value: 0.5
  unit: kg
  source: "chosen: m_p of eq 33, piston, rod and the share of the vane linkage"
piston_damping_ns_per_m:
  value: 200.0
  unit: N s/m
  source: "chosen: f_p of eq 33, seal and linkage viscous friction (10 N at 50 mm/s)"
internal_leakage_resistance_pa_s_per_m3:
  value: 3.0e+12
  unit: Pa s/m^3
  source: "chosen: R_i of eqs 29-30 (N s/m^5), 0.002 L/min per bar past the piston seal"
stop_stiffness_n_per_mm:
  value: 1.0e+6
  unit: N/mm
  source: "chosen: k_seat of eq 34; 720 N penetrates 0.7 um, stop frequency 7 kHz (h omega = 0.45)"
stop_damping_ns_per_m:
  value: 2.0e+4
  unit: N s/m
  source: "chosen: f_seat of eq 34, damping ratio 0.45 of the stop contact"
axial_gravity_mps2:
  value: 0.0
  unit: m/s^2
  source: "chosen: component of g along the solenoid, spool and piston axes (weights W_c, W_s, W_p of eqs 4, 12, 33); 0 for horizontal axes"
initial_position_mm:
  value: 0.0
  unit: mm
  source: "chosen: actuator retracted on its stop at start; the other states start at the calibrated null"

# --- supply and integration ---
supply_pressure_bar:
  value: 9.0
  unit: bar
  source: "seed 003 III.A: pump pressure regulated at 9 bar; default of the supply_pressure_bar input and the null calibration point"
return_pressure_bar:
  value: 0.0
  unit: bar
  source: "chosen: return to the tank at atmospheric (gauge 0); default of the return_pressure_bar input"
substep_s:
  value: 1.0e-5
  unit: s
  source: "seed 003 IV.B: fixed-step ODE3 (Bogacki-Shampine) with step 1e-5 s, the model's real-time configuration"
