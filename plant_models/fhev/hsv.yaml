# PWM high-speed solenoid valve (HSV 9 of Fig 5) of the FHEV main clutch, seed 000 section 4.1, eqs (7)-(9).
# Seed 000 prints the equations but no HSV data; its one figure is Fig 7 (section 4.3.1): at 60 % duty
# and a 14 V pulsed supply, opening time ~ closing time ~ 4 ms. The values below are a normally closed
# 2/3 ball valve sized for that figure and for the clutch fill time of Fig 8 (see clutch_actuator.yaml);
# tests/test_fhev_hsv.py holds them to it. Derived (at 14 V, 20 bar):
#   R_iron = L_m / (mu0 mu_r A) = 1.59e5 1/H (0.02 mm of air); R_delta = 3.98e6 1/H closed, 2.39e6 open;
#   L = N^2 / (R_delta + R_iron) = 25.5 mH closed (L/R 2.1 ms), 41.5 mH open (3.5 ms);
#   steady flux density 0.92 T closed, 1.49 T open (below saturation: iron taken as linear);
#   F_mag steady 33 N closed, 88 N open, against 15.7 N to lift the ball (preload 18 N - A_0 p_s 2.3 N)
#   and 17.7 N at full travel; ball natural frequency 225 Hz, damping ratio 2.1;
#   full-open flow 4.8 L/min at 20 bar across one port.
mode:
  value: switched
  unit: "-"
  source: "chosen: 'switched' integrates eqs 7-8 with the PWM voltage; 'averaged' runs eq 9 as printed with the duty through a lag (for speed)"
pwm_frequency_hz:
  value: 50.0
  unit: Hz
  source: "chosen: not printed; at 60 % duty the 4 ms closing of Fig 7 must fit in the 40 % off-time, so f <= 100 Hz; 50 Hz is usual for PWM clutch/transmission HSVs (seed 000 cites Cho et al. 2002)"
off_voltage_v:
  value: 0.0
  unit: V
  source: "seed 000 4.3.1 '14 V input pulsed voltage' (Fig 7): a unipolar 0/14 V pulse, the driver freewheels in the off-time; < 0 models a fast-discharge (reverse-voltage) driver"
coil_turns:
  value: 325
  unit: "-"
  source: "chosen: N of eq 7; with R_cir sets L/R ~ 2-3.5 ms and the pull-in force for the 4 ms of Fig 7"
coil_resistance_ohm:
  value: 12.0
  unit: ohm
  source: "chosen: R_cir of eq 7; 1.17 A at 14 V (automotive on/off solenoid valves: 3-15 ohm)"
pole_area_mm2:
  value: 100.0
  unit: mm^2
  source: "chosen: A of eq 7 (11.3 mm pole face); keeps the open-position flux density at 1.49 T"
max_air_gap_mm:
  value: 0.25
  unit: mm
  source: "chosen: g_max of eq 7, the working gap with the ball on its supply seat"
series_air_gap_mm:
  value: 0.25
  unit: mm
  source: "chosen: g_ser of eq 7 (non-magnetic shim and radial gaps); limits the open-position flux so the release (closing) delay matches the pull-in delay"
iron_path_length_mm:
  value: 40.0
  unit: mm
  source: "chosen: L_m of eq 7 (H_m L_m with linear iron: Phi L_m / (mu0 mu_r A))"
iron_relative_permeability:
  value: 2000.0
  unit: "-"
  source: "chosen: soft magnetic steel below saturation"
moving_mass_g:
  value: 5.0
  unit: g
  source: "chosen: m_s of eq 8, armature + push rod + ball"
spring_stiffness_n_per_mm:
  value: 10.0
  unit: N/mm
  source: "chosen: K_s of eq 8"
spring_preload_mm:
  value: 1.8
  unit: mm
  source: "chosen: x_s0 of eq 8 (18 N preload: holds the ball against A_0 p_s up to 159 bar)"
viscous_damping_ns_per_m:
  value: 30.0
  unit: N s/m
  source: "chosen: C_v of eq 8, oil-filled armature chamber (squeeze film); damping ratio 2.1"
ball_seat_area_mm2:
  value: 1.13
  unit: mm^2
  source: "chosen: A_0 of eq 8, 1.2 mm supply seat (F_s = A_0 p_s, opening)"
ball_travel_mm:
  value: 0.2
  unit: mm
  source: "chosen: x_max, ball lift between the supply and recycle seats (<= g_max)"
ball_restitution:
  value: 0.0
  unit: "-"
  source: "chosen: plastic impact on the seats (oil film), no bounce"
flow_coefficient:
  value: 0.611
  unit: "-"
  source: "seed 003 (EMFS valves: C_d = 0.611); C_d of eq 9, not printed in seed 000"
throttling_area_mm2:
  value: 1.9
  unit: mm^2
  source: "chosen: A_d of eq 9 (1.56 mm bore, both ports); sized for the 0.11 s piston response of Fig 8 (tests/test_fhev_clutch_actuator.py)"
oil_density_kg_m3:
  value: 850.0
  unit: kg/m^3
  source: "chosen: rho of eq 9, ATF / hydraulic mineral oil at 40-80 C"
laminar_dp_bar:
  value: 0.05
  unit: bar
  source: "chosen: below ~0.05 bar the orifice flow turns linear (laminar) so the kernel is smooth at dp = 0; changes the flow by < 1 % above 0.35 bar"
avg_lag_s:
  value: 0.01
  unit: s
  source: "chosen: averaged mode, lag of the mean opening behind the duty = half a PWM period at 50 Hz (a duty change takes effect at the next period start, on average half a period later)"
supply_pressure_bar:
  value: 20.0
  unit: bar
  source: "chosen: default line pressure of the pump / relief valve 2 / accumulator 5 of Fig 5, not printed; 20 bar gives ~3.7 kN on the clutch (275 Nm static with driveline.yaml's plates)"
substep_s:
  value: 1.0e-5
  unit: s
  source: "chosen: ODE3 substep in switched mode; PWM edges within 0.05 % of the period; opening/closing times change by < 0.01 ms at 5e-6 or 2e-5"
