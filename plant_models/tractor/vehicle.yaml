# Longitudinal vehicle dynamics of the tractor (seed 004 section 3.7, eqs 3.9-3.16, Table II, Figs
# 3.26-3.28): one mass on four equal tyres with a constant friction coefficient,
#   m dV/dt = F_traction - F_load (3.9),  F_traction = mu_r T_out / R_wheel (3.10),
#   F_load = F_roll + F_drag + F_damp + F_gravity (3.11-3.16), the slope beta in degrees.
# The mass: Table II gives 2200 kg, the mass of the step-response simulation (section 4 a); the grade
# simulation (Fig 4.6) and the drawbar pull of Table III use the tractor's 44,000 lb = 19958 kg (a rig
# config or a test sets vehicle.mass_kg). The thesis prints no brake force (Fig 3.27 shows only the
# block): the maximum brake force is chosen. The drawbar load is the rig's: a load car pulling back.
mass_kg:
  value: 2200.0
  unit: "kg"
  source: "seed 004 Table II: Vehicle mass m = 2200 kg (the step response, section 4 a); the grade and
    drawbar simulations use 44,000 lb = 19958 kg (sections 4.1 and 5), set by the config or the test"
drag_coefficient_n_per_mps2:
  value: 6.0
  unit: "N/(m/s)^2"
  source: "seed 004 Table II: Drag coefficient alpha = 6 N/(m/s)^2 (eq 3.14)"
bearing_damping_nms_per_rad:
  value: 0.035
  unit: "N m s/rad"
  source: "seed 004 Table II: Bearing damping coefficient b_w = 0.035 N m s/rad; F_damp = b_w V / R_wheel
    (eq 3.16) as printed"
wheel_radius_m:
  value: 0.5
  unit: "m"
  source: "seed 004 Table II: Radius of tire R_wheel = 0.5 m"
rolling_coefficient:
  value: 0.015
  unit: "-"
  source: "seed 004 Table II: Friction coefficient mu_f = 0.015 (eq 3.13). Section 5's drawbar pull uses
    C = 20 lb per 1000 lb on good concrete, i.e. 0.020: the Table III test sets that"
gravity_mps2:
  value: 9.81
  unit: "m/s^2"
  source: "seed 004 Table II: Gravity acceleration g = 9.81 m/s^2"
traction_coefficient:
  value: 0.9
  unit: "-"
  source: "seed 004 Table II: Traction coefficient mu_r = 0.9 (eq 3.10)"
max_brake_force_kn:
  value: 100.0
  unit: "kN"
  source: "chosen (not printed; Fig 3.27 'Brake and Other Forces' shows the block only): the force at 100 %
    brake demand, 0.51 g at 44,000 lb (a tractor's service brakes, ~0.5 g) and 4.6 g at 2200 kg"
initial_speed_kmh:
  value: 0.0
  unit: "km/h"
  source: "chosen: at rest"
substep_s:
  value: 1.0e-3
  unit: "s"
  source: "chosen: ODE3 substep, the composite's coupling step; the vehicle's own dynamics are slow (the
    drag time constant m / (2 alpha V) is minutes)"
