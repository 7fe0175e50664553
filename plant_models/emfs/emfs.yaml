# The whole EMFS plant (seed 003 Fig 14): how the components are coupled. Each component has its
# own file: igv.yaml, pts.yaml (servo.py), fuel_metering.yaml, supply.yaml, sensors.yaml; override
# their values from a rig config with prefixed names (igv.null_voltage_v, supply.pump_max_speed_rpm).
coupling_step_s:
  value: 1.0e-3
  unit: "s"
  source: "chosen: the servos and the supply line exchange pressure and flow every 1 ms (the rig step); the line's own time constant (~20 ms) is 20x longer, and each servo advance call has a fixed set-up cost (its parameters loaded into registers) that a finer exchange would repeat"
metering_flow_lpm_per_pph:
  value: 0.0105
  unit: "L/min per PPH"
  source: "chosen: diesel at 0.83 kg/L: 1 PPH = 0.4536 kg/h = 0.00911 L/min, plus 15 % bypass of the metering head regulator"
initial_supply_pressure_bar:
  value: 9.0
  unit: "bar"
  source: "seed 003 III: the rig starts with the pump running and the supply regulated at 9 bar"
