# EMFS test-rig sensors (seed 003 V.B-V.C): LVDTs, pressure transducer, pump speed pickup.
lvdt_noise_mm:
  value: 0.01
  unit: "mm"
  source: "chosen: LVDT + conditioning noise, 1 sigma"
lvdt_resolution_mm:
  value: 0.005
  unit: "mm"
  source: "chosen: 16-bit DAQ (NI USB-6363, seed 003 V.C) over +-10 V on a 60 mm LVDT, rounded up"
lvdt_range_mm:
  value: 100.0
  unit: "mm"
  source: "dbc/agt1500_emfs.dbc IGV_Position / PTS_Position range"
valve_lvdt_noise_pct:
  value: 0.02
  unit: "%"
  source: "chosen: metering valve LVDT noise, 1 sigma"
valve_lvdt_resolution_pct:
  value: 0.01
  unit: "%"
  source: "chosen: DBC resolution of MeteringValvePosition"
pressure_noise_bar:
  value: 0.02
  unit: "bar"
  source: "chosen: 0-20 bar transducer, 0.1 % FS noise"
pressure_resolution_bar:
  value: 0.01
  unit: "bar"
  source: "chosen: DBC resolution of SupplyPressure"
pressure_range_bar:
  value: 20.0
  unit: "bar"
  source: "dbc/agt1500_emfs.dbc SupplyPressure range"
pickup_pulses_per_rev:
  value: 29
  unit: "pulses/rev"
  source: "seed 003 V.C: 'with each rotation the speed pickup read 29 signals'"
pickup_gate_s:
  value: 0.1
  unit: "s"
  source: "chosen: pulse-count gate; 20.7 r/min per count, refreshed at 10 Hz (EMFS_Supply is sent every 100 ms)"
noise_seed:
  value: 2026
  unit: "-"
  source: "chosen: fixed seed so virtual-time runs repeat exactly"
