# Hydraulic cylinder of the FHEV wet main clutch (cylinder 7 of Fig 5), seed 000 section 4.2, eq (10),
# with the free travel and the plates of the three engagement phases of 4.2, and the reversing valve 10.
# Seed 000 prints no data; its figure is Fig 8 (4.3.2): piston displacement response ~0.11 s, overshoot
# within 0.05 mm. Values are a compact wet K0 clutch chosen for that figure with hsv.yaml, and held to it
# by tests/test_fhev_clutch_actuator.py. Derived: lift-off at 1.2 bar (preload 240 N), free travel
# covered at 1.35 bar; at 20 bar the plates carry ~3.7 kN; the pack compliance A_p^2/k_c = 5e-13 m^3/Pa
# dwarfs the oil's V_0/beta = 1.7e-14; hydraulic-mechanical mode ~3.4 kHz (zeta 0.15) in contact; eq 13
# dominant pole 54 1/s at 50 % duty.
piston_area_cm2:
  value: 20.0
  unit: cm^2
  source: "chosen: A_p of eq 10, annular piston of a wet multi-plate main clutch"
piston_mass_kg:
  value: 0.5
  unit: kg
  source: "chosen: m_p of eq 10, piston + pressure plate + moving oil"
return_spring_n_per_mm:
  value: 30.0
  unit: N/mm
  source: "chosen: K_p of eq 10"
return_spring_preload_mm:
  value: 8.0
  unit: mm
  source: "chosen: x_p0 of eq 10 (240 N: the clutch releases against ~1.2 bar residual pressure)"
viscous_damping_ns_per_m:
  value: 500.0
  unit: N s/m
  source: "chosen: B_0 of eq 10, seal friction and oil shear"
free_travel_mm:
  value: 1.0
  unit: mm
  source: "chosen: delta of 4.2, plate clearance eliminated before the plates touch (phase 1)"
pack_stiffness_n_per_mm:
  value: 8000.0
  unit: N/mm
  source: "chosen: clutch pack (cushion + plates) contact stiffness after delta (phases 2-3); 0.46 mm compression at 3.7 kN"
pack_damping_ns_per_m:
  value: 2000.0
  unit: N s/m
  source: "chosen: contact damping of the pack; the plate force stays >= 0"
max_travel_mm:
  value: 2.5
  unit: mm
  source: "chosen: piston stroke limit (pack fully compressed); never reached below 100 bar"
dead_volume_cm3:
  value: 20.0
  unit: cm^3
  source: "chosen: V_0 of eq 10, cylinder initial volume + line from the HSV working port"
bulk_modulus_mpa:
  value: 1200.0
  unit: MPa
  source: "chosen: beta of eq 10, effective bulk modulus of ATF with hose and entrained air (1.5-1.7 GPa pure oil)"
leakage_lpm_per_bar:
  value: 0.002
  unit: L/min/bar
  source: "chosen: laminar leakage past the piston seals (0.04 L/min at 20 bar)"
reversing_valve_flow_lpm:
  value: 10.0
  unit: L/min
  source: "chosen: rated flow of reversing valve 10 (Fig 5), energised to release the clutch to the tank"
reversing_valve_dp_bar:
  value: 10.0
  unit: bar
  source: "chosen: pressure drop at the rated flow"
laminar_dp_bar:
  value: 0.05
  unit: bar
  source: "chosen: laminar transition of the reversing-valve orifice (as the HSV's)"
min_pressure_bar:
  value: 0.0
  unit: bar
  source: "chosen: cavitation clamp at the tank pressure (gauge): below it air comes out of solution; the void volume is neglected"
input_mode:
  value: flow
  unit: "-"
  source: "chosen: stand-alone input, 'flow' (net valve flow) or 'pressure' (imposed); ignored in hydraulics.py"
substep_s:
  value: 2.0e-5
  unit: s
  source: "chosen: ODE3 substep; stiffest modes 3.4 kHz (h w = 0.42) and the laminar orifice at p ~ 0 (h lambda ~ 1); unstable above ~1e-4"
