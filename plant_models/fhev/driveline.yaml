# Wet multi-plate main clutch and driveline of the FHEV (seed 000 section 5.1, eqs 14-15, Fig. 1/9):
#   engine -- main clutch -- ISG -- DCT (i_DCT, eta_t) -- final drive i_a -- wheels -- vehicle,
# with the clutch slip/lock logic of seed 001 (eqs 87-93) and its chassis road loads (eqs 94-100).
# Seed 000 prints no vehicle, inertia, clutch or gearbox data: the vehicle body is the sedan of
# seed 002 (Table, "Vehicle"), the rest is chosen for a compact full hybrid and says so.
#
# Inertias
engine_inertia_kgm2:
  value: 0.18
  unit: "kg m^2"
  source: "chosen: I_e of seed 000 eq 14 (crankshaft + damper flywheel + clutch drum of a 1.5-2.0 L four-cylinder, 0.15-0.25 typical)"
isg_inertia_kgm2:
  value: 0.08
  unit: "kg m^2"
  source: "chosen: I_m of seed 000 eq 14 (ISG rotor ~0.055 + clutch hub + DCT input shafts ~0.025, referred to the ISG shaft)"
wheel_rot_inertia_kgm2:
  value: 3.8
  unit: "kg m^2"
  source: "chosen: four wheels with tyres (4 x 0.9) + differential and half-shafts (0.2), at the wheel; I_w of eq 14 = this + m r_w^2 (seed 001 eq 100)"
# Vehicle (seed 002 sedan) and road loads (seed 001 eqs 94-100)
vehicle_mass_kg:
  value: 1535.0
  unit: "kg"
  source: "seed 002 vehicle table (sedan, 1535 kg)"
wheel_radius_m:
  value: 0.327
  unit: "m"
  source: "seed 002 vehicle table (tire radius 0.327 m); no tyre slip: v = omega_w r_w"
drag_coefficient:
  value: 0.27
  unit: "-"
  source: "seed 002 vehicle table (coefficient of drag 0.27); C_d of seed 001 eq 95"
frontal_area_m2:
  value: 2.0
  unit: "m^2"
  source: "seed 002 vehicle table (frontal area 2 m^2); A of seed 001 eq 95"
air_density_kgm3:
  value: 1.2
  unit: "kg/m^3"
  source: "chosen: air at 20 degC, 1 atm (rho of seed 001 eq 95)"
rolling_coeff_0:
  value: 0.010
  unit: "-"
  source: "chosen: C_r,0 of seed 001 eq 96, passenger-car tyre on dry asphalt (0.008-0.012)"
rolling_coeff_1:
  value: 4.0e-6
  unit: "s^2/m^2"
  source: "chosen: C_r,1 of seed 001 eq 96; +0.0036 at 30 m/s (speed rise of passenger-car rolling resistance, ~35 % at 110 km/h)"
gravity_mps2:
  value: 9.81
  unit: "m/s^2"
  source: "g of seed 001 eqs 96-98"
standstill_speed_radps:
  value: 0.05
  unit: "rad/s (at the wheel)"
  source: "seed 002 eqs 17-18 (omega_min, value not printed; chosen 0.05 rad/s = 1.6 cm/s): below it brake and rolling resistance ramp linearly with wheel speed instead of sgn(), so a held vehicle creeps at most omega_min x (holding torque / brake torque)"
# Gearbox
dct_ratios:
  value: [3.76, 2.27, 1.53, 1.12, 0.89, 0.74, 0.62]
  unit: "- (gears 1..7; gear 0 = neutral)"
  source: "chosen: i_DCT of seed 000 eq 14; a seven-speed dry/wet DCT spread of 6.1 (DQ200-like ratios)"
final_drive_ratio:
  value: 4.1
  unit: "-"
  source: "chosen: i_a of seed 000 eq 14; overall 15.4 in first gear, 2.54 in seventh (3300 r/min at 160 km/h)"
transmission_efficiency:
  value: 0.95
  unit: "-"
  source: "chosen: eta_t of seed 000 eq 14 (DCT + final drive); applied as eta^sgn(power) (seed 001 eq 84), so it also loses power when driving backwards through the box"
# Main clutch (seed 000 section 4; seed 001 eq 91)
clutch_outer_radius_m:
  value: 0.080
  unit: "m"
  source: "chosen: r_o of a wet multi-plate K0 clutch in a P2 hybrid module"
clutch_inner_radius_m:
  value: 0.062
  unit: "m"
  source: "chosen: r_i; mean radius r_m = (2/3)(r_o^3 - r_i^3)/(r_o^2 - r_i^2) = 71.4 mm (uniform pressure)"
clutch_friction_surfaces:
  value: 8
  unit: "-"
  source: "chosen: n_f, four lined plates with two faces each"
mu_dynamic:
  value: 0.11
  unit: "-"
  source: "chosen: slipping friction coefficient, paper lining on steel in ATF (0.10-0.13)"
mu_static:
  value: 0.13
  unit: "-"
  source: "chosen: static friction coefficient (breakaway), ~1.2 x mu_dynamic for wet paper linings; T_cs = mu_s n_f r_m F_n = 74 Nm per kN"
lock_slip_radps:
  value: 0.1
  unit: "rad/s"
  source: "chosen: the clutch locks at a slip zero-crossing, or when the slip is below this (~1 r/min) and still falling; not the VCU's 50 r/min calibration (seed 000 section 5.2 phase 5), which is a control threshold"
engine_no_reverse:
  value: 1
  unit: "0/1"
  source: "chosen: while the clutch slips the crankshaft cannot be driven backwards (compression and friction hold it at rest), so an engine drag torque at standstill does not spin it in reverse"
# Jerk output
jerk_filter_hz:
  value: 10.0
  unit: "Hz"
  source: "chosen: jerk = derivative of the vehicle acceleration through a 2nd-order low-pass at this cut-off (accelerometer-like); seed 000 section 6 does not state its filter"
jerk_filter_damping:
  value: 0.7071
  unit: "-"
  source: "chosen: Butterworth damping of the jerk filter"
# Switches and integration
losses_enabled:
  value: 1
  unit: "0/1"
  source: "chosen: 0 sets eta_t = 1 and removes aerodynamic drag and rolling resistance (energy checks); grade and brakes stay inputs"
substep_s:
  value: 1.0e-4
  unit: "s"
  source: "chosen: ODE3 substep; the fastest mode (slipping clutch with the ISG side in neutral) is a free integrator, the brake ramp has 1/(600 s^-1), the jerk filter 63 rad/s"
# Initial state
initial_vehicle_speed_kmh:
  value: 0.0
  unit: "km/h"
  source: "chosen: at rest"
initial_gear:
  value: 0
  unit: "-"
  source: "chosen: neutral"
initial_engine_speed_rpm:
  value: 0.0
  unit: "r/min"
  source: "chosen: engine at rest"
initial_isg_speed_rpm:
  value: 0.0
  unit: "r/min"
  source: "chosen: ISG at rest (used in neutral only; in gear the ISG speed follows the wheels)"
initial_clutch_locked:
  value: 0
  unit: "0/1"
  source: "chosen: clutch open (1 starts locked with the engine at the ISG speed)"
