# DECU fuel-flow loop: power lever angle -> demanded fuel flow -> FMS command voltage.
# Seed 003 gives the plant (eq 35) and its scale (flow voltage x 100 = PPH) but not the DECU's
# schedules or gains: those below are chosen and say why.
pla_schedule_deg:
  value: [0.0, 10.0, 30.0, 60.0, 90.0, 120.0]
  unit: "deg"
  source: "chosen: power lever travel 0-120 deg as in dbc/agt1500_emfs.dbc RIG_Operator.PowerLeverAngle"
pla_schedule_pph:
  value: [180.0, 180.0, 320.0, 560.0, 850.0, 1000.0]
  unit: "PPH"
  source: "chosen: ground idle ~180 PPH to full power ~1000 PPH, typical of a 1500 hp regenerative turbine (about 0.45-0.6 lb/hp/h at full power)"
demand_rate_pph_per_s:
  value: 400.0
  unit: "PPH/s"
  source: "chosen: acceleration/deceleration limit on the demand, so a lever slam takes ~2 s idle to full"
plant_dc_gain:
  value: 1.954
  unit: "V/V"
  source: "calibration: DC gain of the stable realisation of seed 003 eq 35 (see plant_models/emfs/fuel_metering.yaml); used only as feed-forward"
pph_per_volt:
  value: 100.0
  unit: "PPH/V"
  source: "seed 003 IV.C: flow voltage x 100 = PPH"
kp_v_per_pph:
  value: 0.0015
  unit: "V/PPH"
  source: "chosen: loop gain 0.3 at DC with the plant's 1.95 V/V x 100 PPH/V; keeps the lightly damped plant (zeta 0.72) without overshoot"
ki_v_per_pph_s:
  value: 0.012
  unit: "V/(PPH s)"
  source: "chosen: integral time kp/ki = 0.125 s, about the plant's rise time"
command_min_v:
  value: 0.0
  unit: "V"
  source: "dbc/agt1500_emfs.dbc DECU_FuelCmd.FuelMeterCmd minimum"
command_max_v:
  value: 10.0
  unit: "V"
  source: "dbc/agt1500_emfs.dbc DECU_FuelCmd.FuelMeterCmd maximum"
flow_tolerance_pph:
  value: 15.0
  unit: "PPH"
  source: "chosen: |demand - flow| within which the loop reports 'on target' (1.5 % of full scale)"
