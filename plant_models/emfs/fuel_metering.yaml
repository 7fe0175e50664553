# Fuel metering system (FMS) of the AGT-1500 EMFS, seed 003 section IV.C.
# Black-box model identified by the paper with MATLAB's System Identification Toolbox:
#   G(s) = (5.245 s^3 + 106.1 s^2 - 4.232 s + 10.4) / (s^4 + 10.6 s^3 + 54.1 s^2 - 1.147 s + 4.644)   (35)
# input: FMS command voltage [V]; output: flow voltage [V]; flow [PPH] = flow voltage x 100.
#
# Realisation (checked in tests/test_fuel_metering.py):
#   The printed denominator has roots -5.319 +- 5.111j and +0.0189 +- 0.2915j: the second pair is in
#   the right half plane, so the printed G(s) is unstable and cannot run as a plant for more than a
#   few seconds (its step response oscillates with growing amplitude at 0.29 rad/s, period 21.6 s).
#   Flipping the sign of the -1.147 s coefficient (the likely misprint) gives -0.0022 +- 0.2933j:
#   nearly undamped, still not a fuel valve. In both cases the pair sits next to the numerator zeros
#   +0.0223 +- 0.3119j (7 % of the pole magnitude apart): an identification artefact of a slow
#   drift in the bench data, with residues 0.042 against 8.1 for the fast pair.
#   We use the minimal realisation: cancel pole/zero pairs closer than cancel_rel_tol x |pole|, which
#   removes that pair and leaves the stable, well-damped second-order model
#       G_r(s) = 5.245 (s + 20.273) / (s^2 + 10.638 s + 54.416),   DC gain 1.954 V/V,
#   with the printed leading coefficient, so the first instants of a step are those of (35). Over the
#   first 2 s its step response stays within 0.9 % of the printed one (the printed response then
#   starts to drift away on its unstable mode).
num_printed:
  value: [5.245, 106.1, -4.232, 10.4]
  unit: "V/V numerator coefficients of s^3..s^0 (units s^-k)"
  source: "seed 003 eq 35"
den_printed:
  value: [1.0, 10.6, 54.1, -1.147, 4.644]
  unit: "denominator coefficients of s^4..s^0 (units s^-k)"
  source: "seed 003 eq 35 (as printed; the s^1 coefficient's sign is suspect, see header)"
realisation:
  value: minimal
  unit: "-"
  source: "chosen: 'minimal' cancels the near pole/zero pair (stable); 'printed' runs (35) as is (unstable, for comparison only)"
cancel_rel_tol:
  value: 0.1
  unit: "fraction of |pole|"
  source: "chosen: the RHP pair is 0.071 |p| from its zeros; the fast poles are >3 |p| from any zero"
pph_per_volt:
  value: 100.0
  unit: "PPH/V"
  source: "seed 003 IV.C: flow voltage x 100 = PPH"
valve_full_flow_pph:
  value: 1500.0
  unit: "PPH"
  source: "chosen: metering valve fully open at 1500 PPH (AGT-1500 full-power fuel flow ~ 1000-1200 PPH plus margin); the valve position is reported as flow / this, at the regulated metering head"
backup_flow_pph:
  value: 180.0
  unit: "PPH"
  source: "chosen: fixed backup flow near ground idle for the backup-flow solenoid; the paper does not print it"
