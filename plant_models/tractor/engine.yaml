# Diesel engine of the tractor (seed 004 section 3.3, eq 3.1, Table I, Figs 3.17-3.18): John Deere PSS
# 9.0 L, 6 cylinders, Tier IV, common rail. "ICE is modeled as a lug curve for different throttle values
# (without any transient dynamics)": T_eng = throttle/100 x T_full(w), J_eng dw/dt = T_eng - T_imp (3.1).
# The lug curve itself is a figure (3.18) the text does not print; Table I prints rated power 275.9 kW
# at the rated 2100 r/min and maximum power 303.5 kW, section 4 b the maximum torque, 1525 Nm. The table
# below puts those exactly at 2100 and 1900 r/min (T = P / w); its other points are chosen to the shape
# of a turbo-diesel lug curve (torque rising from the start speed to a plateau, the power bulge before
# rated speed, the governor's droop to zero torque at high idle). The model checks (engine.py, pack)
# that the table gives Table I's rated and maximum power within 0.1 %.
# Not printed: fuel consumption (the thesis has no fuel model), the crankshaft inertia (chosen below).
full_load_speed_rpm:
  value: [600.0, 800.0, 1000.0, 1200.0, 1500.0, 1900.0, 2100.0, 2250.0, 2350.0]
  unit: "r/min"
  source: "chosen points of the lug curve of Fig 3.18 (not printed), from the 600 r/min start speed (section
    4) to a 2350 r/min high idle (chosen); 1900 r/min (chosen) carries the maximum power, 2100 r/min is
    Table I's rated speed"
full_load_torque_nm:
  value: [760.0, 950.0, 1150.0, 1500.0, 1500.0, 1525.374480896534, 1254.5956799729693, 640.0, 0.0]
  unit: "Nm"
  source: "1525.37 Nm at 1900 r/min = Table I maximum power 303.5 kW / w, which is section 4 b's maximum
    torque 1525 Nm (to 0.03 %); 1254.60 Nm at 2100 r/min = Table I rated power 275.9 kW / w; the others
    chosen (lug-curve shape); linear interpolation, held below the first point, 0 past the last. The
    1200 r/min point (1500 Nm: the torque plateau from 1200 r/min of a turbo-diesel, was 1350) is chosen
    for Table III: the thesis' drawbar pull at 7.81 km/h (97.2 kN tractive, the engine at 1220 r/min in
    1st with the 5.9 final drive) needs the plateau there (tests/test_tractor_powertrain.py)"
rated_speed_rpm:
  value: 2100.0
  unit: "r/min"
  source: "seed 004 Table I: Rated RPM 2100 (section 4 b writes 2200 for the simulated engine; Table I kept)"
rated_power_kw:
  value: 275.9
  unit: "kW"
  source: "seed 004 Table I: Rated Power (EC 97/98) 370 hp [275.9 kW]; checked against the table"
max_power_kw:
  value: 303.5
  unit: "kW"
  source: "seed 004 Table I: Maximum Power (EC 97/68) 407 hp [303.5 kW]; checked against the table"
idle_speed_rpm:
  value: 800.0
  unit: "r/min"
  source: "seed 004 section 3.1.5: 'engine speed is more than 800 rpm (which is an idle speed of the ICE)';
    held by the VCU's ICE speed PI, not by the engine map"
start_speed_rpm:
  value: 600.0
  unit: "r/min"
  source: "seed 004 section 4: Control Engine Start RPM = 600; the engine fires at or above it"
stop_speed_rpm:
  value: 590.0
  unit: "r/min"
  source: "seed 004 section 4: Control Engine Stop RPM = 590; the engine stops below it"
crankshaft_inertia_kgm2:
  value: 2.5
  unit: "kg m^2"
  source: "chosen (not printed; eq 3.1 names J_eng): crankshaft, flywheel and damper of a 9 L six-cylinder
    diesel, 2-3 kg m^2; used in speed_mode free"
damping_nm_s_per_rad:
  value: 0.0
  unit: "N m/(rad/s)"
  source: "seed 004 eq 3.1: no friction term (the lug curve is net torque); a parameter for stand-alone use"
speed_mode:
  value: imposed
  unit: "-"
  source: "chosen: 'imposed' (crankshaft speed from the driveline, coupled use) or 'free' (eq 3.1
    integrated, stand-alone)"
initial_speed_rpm:
  value: 0.0
  unit: "r/min"
  source: "chosen: engine at rest (speed_mode free)"
substep_s:
  value: 1.0e-3
  unit: "s"
  source: "chosen: ODE3 substep; the map has no dynamics, the inertia mode is slow (w changes by at most
    T_full / J = 610 rad/s^2, 6 r/min a substep)"
