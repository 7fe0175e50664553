# DECU IGV/PTS position loops and safe state (seed 003). The paper identifies the plant and gives
# the null voltages; the DECU's schedules and gains are chosen here, each with its reason.
igv_null_voltage_v:
  value: 5.5
  unit: "V"
  source: "seed 003 VI.A.1: IGV null voltage, measured on the test rig (the feed-forward of the loop)"
pts_null_voltage_v:
  value: 3.3
  unit: "V"
  source: "seed 003 VI.B.1: PTS null voltage"
igv_stroke_mm:
  value: 60.0
  unit: "mm"
  source: "the IGV actuator stroke (plant_models/emfs/igv.yaml, chosen there); the DECU's plausibility range"
pts_stroke_mm:
  value: 45.0
  unit: "mm"
  source: "the PTS actuator stroke (plant_models/emfs/pts.yaml)"
igv_kp_v_per_mm:
  value: 0.5
  unit: "V/mm"
  source: "chosen: with the IGV's ~20 mm/s per volt near null the loop's time constant is ~0.1 s; a 20 % stroke step settles (2 %) in ~0.6 s with < 1 % overshoot (tests/test_emfs_decu.py)"
pts_kp_v_per_mm:
  value: 0.6
  unit: "V/mm"
  source: "chosen: the PTS moves ~14 mm/s per volt near null: ~0.12 s time constant, < 2 % overshoot on a 20 % step"
igv_ki_v_per_mm_s:
  value: 1.0
  unit: "V/(mm s)"
  source: "chosen: integral time kp/ki = 0.5 s; with integrator separation it removes the null offset within the settling time"
pts_ki_v_per_mm_s:
  value: 1.2
  unit: "V/(mm s)"
  source: "chosen: integral time 0.5 s, as for the IGV"
igv_demand_rate_mm_per_s:
  value: 40.0
  unit: "mm/s"
  source: "chosen: demand rate limit below the actuator's slew at the command limits, so the loop follows without windup"
pts_demand_rate_mm_per_s:
  value: 30.0
  unit: "mm/s"
  source: "chosen: as for the IGV, for the slower PTS"
solenoid_min_v:
  value: 0.0
  unit: "V"
  source: "dbc/agt1500_emfs.dbc IGV/PTS_SolenoidVoltage minimum"
solenoid_max_v:
  value: 12.0
  unit: "V"
  source: "dbc/agt1500_emfs.dbc maximum (12 V supply, seed 003 V.A)"
igv_schedule_pla_deg:
  value: [0.0, 10.0, 60.0, 120.0]
  unit: "deg"
  source: "chosen: power lever breakpoints (idle, low power, mid, full)"
igv_schedule_position_mm:
  value: [10.0, 10.0, 35.0, 50.0]
  unit: "mm"
  source: "chosen: inlet guide vanes open with power (more air flow at high power)"
pts_schedule_pla_deg:
  value: [0.0, 10.0, 60.0, 120.0]
  unit: "deg"
  source: "chosen: same breakpoints as the IGV"
pts_schedule_position_mm:
  value: [35.0, 35.0, 20.0, 12.0]
  unit: "mm"
  source: "chosen: power turbine stators close from the idle (low-load) to the full-power setting"
integrate_within_mm:
  value: 1.0
  unit: "mm"
  source: "chosen: integrate only within 1 mm of the demand: the integrator takes up the null offset (supply and load move the null by ~0.1 V) without winding up during a step's ramp"
position_range_tolerance_mm:
  value: 2.0
  unit: "mm"
  source: "chosen: an LVDT reading more than 2 mm outside the stroke is implausible (sensor or wiring fault)"
safe_retract_offset_v:
  value: 1.5
  unit: "V"
  source: "chosen: 1.5 V below null retracts both actuators to their end stops in ~1-2 s open loop (~25 mm/s IGV)"
e2e_error_codes:
  value: [2, 3]
  unit: "-"
  source: "rig.e2e.E2EStatus order as reported by Message.$e2e: 2 WRONG_SEQUENCE, 3 CRC_ERROR"
