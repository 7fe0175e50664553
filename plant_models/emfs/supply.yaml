# EMFS supply: pump drive, main pump, 9 bar regulator (seed 003 III, V.A). The paper prints the
# regulated pressure and the pump's top speed; the rest is chosen for a small gear pump rig.
regulated_pressure_bar:
  value: 9.0
  unit: "bar"
  source: "seed 003 III: 'In order to regulate the pump pressure at 9 bars, a pressure regulator valve is used'"
regulator_band_bar:
  value: 0.3
  unit: "bar"
  source: "chosen: the regulator opens 0.3 bar below 9 bar and passes its rated flow at 9 bar (a stiff relief-type regulator)"
regulator_rated_flow_lpm:
  value: 10.0
  unit: "L/min"
  source: "chosen: the pump's delivery at about 3000 r/min, all spilled when the servos draw nothing"
pump_max_speed_rpm:
  value: 4500.0
  unit: "r/min"
  source: "seed 003 V.C: motor up to 4500 r/min"
pump_displacement_cm3_per_rev:
  value: 3.5
  unit: "cm^3/rev"
  source: "chosen: a small gear pump; 15.0 L/min at 4500 r/min with the efficiency below"
pump_volumetric_efficiency:
  value: 0.95
  unit: "-"
  source: "chosen: typical of a gear pump at 9 bar"
bulk_modulus_mpa:
  value: 1300.0
  unit: "MPa"
  source: "chosen: diesel fuel with a little entrained air (1.3-1.5 GPa for pure diesel)"
line_volume_cm3:
  value: 150.0
  unit: "cm^3"
  source: "chosen: pump outlet, filter housing and lines to the three valves"
leakage_lpm_per_bar:
  value: 0.01
  unit: "L/min/bar"
  source: "chosen: pump slip and valve clearances, 0.09 L/min at 9 bar"
drive_time_constant_s:
  value: 0.3
  unit: "s"
  source: "chosen: AC inverter + motor + belt drive responding to a set-point change"
drive_max_acceleration_rpm_per_s:
  value: 3000.0
  unit: "r/min/s"
  source: "chosen: the inverter's acceleration ramp (0 to 4500 r/min in 1.5 s)"
substep_s:
  value: 1.0e-4
  unit: "s"
  source: "chosen: the exact per-regime step (supply.py advance) is stable at any step; 0.1 ms keeps the regime switch (regulator opening) within 0.1 ms, against the line's ~20 ms time constant"
initial_speed_rpm:
  value: 0.0
  unit: "r/min"
  source: "chosen: the rig starts with the pump stopped"
initial_pressure_bar:
  value: 0.0
  unit: "bar"
  source: "chosen: unpressurised at start"
