# Mean-value engine of the FHEV, seed 000 section 2.1 eqs 1-5 (Hendricks' MVEM); friction seed 002 eq 8.
# Held against seed 000 section 2.2: "response time of engine output torque from 0 to 64 Nm is
# approximately 0.28 s", "a slight overshoot" (tests/test_fhev_engine.py).
#
# Engine: a 1.5 L port-injected (MFI) four-stroke four-cylinder gasoline engine, the usual size
# for a C-segment full hybrid; with Hendricks' single-valve volumetric efficiency (S_i, y_i) and
# the seed 002 friction it makes 104-106 Nm at full load (1500-2500 r/min), so the seed's
# 0 -> 64 Nm step is a part-throttle step: at 1500 r/min, throttle 8.1 -> 15.6 deg, MAP 31 -> 74 kPa.
# Measured (tests): 95 % of 64 Nm after 0.266 s, 64 Nm first reached after 0.33 s, overshoot 2.5 %.
speed_mode:
  value: imposed
  unit: "-"
  source: "chosen: 'imposed' (speed is the speed_rpm input: coupled to the driveline, or a dyno) | 'free' (I_e dw/dt = T_e - T_load, eq 5)"
substep_s:
  value: 1.0e-4
  unit: "s"
  source: "chosen: >= 3x below the fastest time constant (throttle linear zone at WOT ~0.3 ms; delay lag at 6000 r/min 5 ms)"
initial_speed_rpm:
  value: 0.0
  unit: "r/min"
  source: "chosen: engine at rest (free mode)"

# --- (1) throttle -------------------------------------------------------------------------------
ambient_pressure_kpa:
  value: 101.325
  unit: "kPa"
  source: "chosen: ISA sea level (P_am of eq 1)"
ambient_temperature_k:
  value: 298.15
  unit: "K"
  source: "chosen: 25 degC (t_am of eq 1)"
gas_constant:
  value: 287.0
  unit: "J/(kg K)"
  source: "chosen: dry air (R of eqs 1-3)"
kappa:
  value: 1.4
  unit: "-"
  source: "chosen: air, ratio of specific heats k of eq 1 (critical ratio 0.528)"
throttle_diameter_mm:
  value: 50.0
  unit: "mm"
  source: "chosen: D of eq 1, a 1.5 L engine's throttle body (45-52 mm)"
throttle_discharge_coeff:
  value: 0.8
  unit: "-"
  source: "chosen: c_t of eq 1, throttle body throat flow coefficient (0.7-0.85)"
throttle_closed_angle_deg:
  value: 0.0
  unit: "deg"
  source: "chosen: alpha0 of eq 1; throttle_deg is measured from the closed stop, b1 = 1 - cos(alpha - alpha0)"
throttle_leak_gps:
  value: 0.5
  unit: "g/s"
  source: "chosen: m_at0 of eq 1, leak past the closed plate in choked flow (1.8 kg/h); scaled by b2/b2_crit so it stops at P_m = P_am"
throttle_pr_linear:
  value: 0.99
  unit: "-"
  source: "chosen: numerical; b2 of eq 1 is continued linearly to 0 between P_r = 0.99 and 1 (its sqrt has an infinite slope at 1)"

# --- (2) intake valve, (3) manifold -----------------------------------------------------------
displacement_l:
  value: 1.5
  unit: "L"
  source: "chosen: V_e of eq 2; the seed's FHEV engine size is not printed (small gasoline engine, 64 Nm part-load step)"
manifold_volume_l:
  value: 2.3
  unit: "L"
  source: "chosen: V_m of eq 3 (plenum + runners + ports, 1.5 x V_e); sets the manifold filling time constant 120 V_m / (n V_e S_i) = 0.13 s at 1500 r/min (choked), which with the delay and the fuelling gives the seed's 0.28 s"
manifold_temperature_k:
  value: 310.0
  unit: "K"
  source: "chosen: t_m of eqs 2-3, isothermal manifold 12 K above ambient (intake heating)"
hendricks_s_i:
  value: 0.952
  unit: "-"
  source: "seed 000 section 2.1, eq 2 (Hendricks: P_m eta_c = S_i P_m - y_i)"
hendricks_y_i_bar:
  value: 0.097
  unit: "bar"
  source: "seed 000 section 2.1, eq 2 (Hendricks' y_i, with P_m in bar: 9.7 kPa)"

# --- (4) fuel film, fuelling --------------------------------------------------------------------
film_fraction_x:
  value: 0.22
  unit: "-"
  source: "seed 000 section 2.1, eq 4 (MFI engine at normal temperature)"
film_time_constant_s:
  value: 0.25
  unit: "s"
  source: "seed 000 section 2.1, eq 4 (tau_u)"
afr_stoich:
  value: 14.7
  unit: "kg air / kg fuel"
  source: "chosen: stoichiometric gasoline"
ecu_film_fraction_x:
  value: 0.38
  unit: "-"
  source: "chosen: the ECU's wall-wetting compensator estimate x^ (0 = plain lambda feed-forward on m_ap; 0.22 with tau^ 0.25 cancels the film exactly); calibrated rich of the true 0.22 as tip-in enrichment: the port fuel leads the air, lambda dips to 0.89 on a tip-in, which gives section 2.2's slight torque overshoot (2.5 %)"
ecu_film_time_constant_s:
  value: 0.35
  unit: "s"
  source: "chosen: the ECU's estimate tau^, rich of the seed's tau_u = 0.25 s (see ecu_film_fraction_x)"

# --- (5) indicated torque ------------------------------------------------------------------------
lower_heating_value_mj_per_kg:
  value: 43.0
  unit: "MJ/kg"
  source: "chosen: H_u of eq 5 (gasoline LHV 42.5-44)"
eta_i0:
  value: 0.38
  unit: "-"
  source: "chosen: eta(n) = eta_i0 - eta_in exp(-n/n0) of eq 5; gross indicated efficiency 0.37 at 2500 r/min full load, 0.34 at 800 r/min"
eta_in:
  value: 0.10
  unit: "-"
  source: "chosen: eta(n) of eq 5, heat-loss penalty at low speed"
eta_n0_rpm:
  value: 1000.0
  unit: "r/min"
  source: "chosen: eta(n) of eq 5"
eta_pm0:
  value: 0.697
  unit: "-"
  source: "chosen: eta(P_m) = P_m0 + P_m1 P_m + P_m2 P_m^2 (P_m in bar) of eq 5, = 1.00 at 1 bar, 0.95 at 0.6 bar, 0.85 at 0.3 bar (residual gas, heat loss at part load)"
eta_pm1_per_bar:
  value: 0.601
  unit: "1/bar"
  source: "chosen: eta(P_m) of eq 5, see eta_pm0"
eta_pm2_per_bar2:
  value: -0.298
  unit: "1/bar^2"
  source: "chosen: eta(P_m) of eq 5, see eta_pm0 (maximum at 1.01 bar)"
eta_lambda_a0:
  value: -1.8195
  unit: "-"
  source: "chosen: eta(lambda) = a0 + a1 lambda + a2 lambda^2 (+ a3 n) of eq 5: = 1 at lambda 1, maximum efficiency at lambda 1.1, maximum torque (eta/lambda) at lambda 0.88 (+3.4 %), zero at 0.44 and 1.76 (misfire)"
eta_lambda_a1:
  value: 5.1692
  unit: "-"
  source: "chosen: eta(lambda) of eq 5, see eta_lambda_a0"
eta_lambda_a2:
  value: -2.3497
  unit: "-"
  source: "chosen: eta(lambda) of eq 5, see eta_lambda_a0"
eta_lambda_a3_per_rpm:
  value: 0.0
  unit: "1/(r/min)"
  source: "chosen: the a3 n term of eq 5's eta(lambda, n) (the OCR shows it); not used"
eta_spark_k0:
  value: 1.0
  unit: "-"
  source: "chosen: eta(theta, n) = k0 + k1 (theta - (k2 n + k3))^2 of eq 5 (the printed form is cut off after k1(theta - (k2 n + k3)); a quadratic about MBT), 1 at MBT"
eta_spark_k1_per_deg2:
  value: -4.0e-4
  unit: "1/deg^2"
  source: "chosen: eta(theta) of eq 5: 4 % torque loss 10 deg off MBT, 16 % at 20 deg"
eta_spark_k2_deg_per_rpm:
  value: 0.0068
  unit: "deg/(r/min)"
  source: "chosen: MBT spark advance k2 n + k3 of eq 5: 15 deg at 800 r/min, 30 deg at 3000 r/min"
eta_spark_k3_deg:
  value: 9.5
  unit: "deg"
  source: "chosen: see eta_spark_k2_deg_per_rpm"
spark_advance_default_deg:
  value: 25.0
  unit: "deg BTDC"
  source: "chosen: default of the spark_advance_deg input (MBT at 2300 r/min; 1 % loss at 1000 or 3500 r/min)"
combustion_delay_rev:
  value: 1.0
  unit: "rev"
  source: "chosen: tau_d of eq 5 = 1 revolution (60/n s, Hendricks' induction-to-power delay), as two first-order lags of tau_d/2"
combustion_delay_min_speed_rpm:
  value: 100.0
  unit: "r/min"
  source: "chosen: numerical floor of n in tau_d = 60/n (cranking)"
torque_min_speed_rpm:
  value: 100.0
  unit: "r/min"
  source: "chosen: numerical floor of w in T_i = H_u eta_i m_f / w (eq 5) near standstill"

# --- drag: friction (seed 002 eq 8) + pumping ---------------------------------------------------
fmep_c0_bar:
  value: 0.97
  unit: "bar"
  source: "seed 002 eq 8: FMEP = 0.97 + 0.15 N/1000 + 0.05 (N/1000)^2 [bar]"
fmep_c1_bar_per_krpm:
  value: 0.15
  unit: "bar/(1000 r/min)"
  source: "seed 002 eq 8"
fmep_c2_bar_per_krpm2:
  value: 0.05
  unit: "bar/(1000 r/min)^2"
  source: "seed 002 eq 8"
exhaust_backpressure_rated_kpa:
  value: 20.0
  unit: "kPa"
  source: "chosen: exhaust back-pressure above ambient at the rated flow (pumping loop P_exh - P_m); quadratic in the flow"
exhaust_rated_flow_gps:
  value: 65.0
  unit: "g/s"
  source: "chosen: cylinder air flow at full load, 5500 r/min for 1.5 L"
crank_inertia_kgm2:
  value: 0.18
  unit: "kg m^2"
  source: "chosen: I_e of eq 5 (free mode), the same value as driveline.yaml engine_inertia_kgm2"
