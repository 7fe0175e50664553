# Parallel-hybrid tractor powertrain plant (seed 004 Fig 3.1): how the components are coupled. Each
# component's own parameters are in engine.yaml, torque_converter.yaml, mechanism.yaml,
# motor_generator.yaml, battery.yaml, transmission.yaml and vehicle.yaml; a rig config overrides them
# with prefixed names (vehicle.mass_kg: 19958, transmission.final_drive_ratio: 5.9).
coupling_step_s:
  value: 1.0e-3
  unit: "s"
  source: "chosen: the engine's and the machine's substep; the fastest coupled modes (the machine's torque
    lag Tc = 26.7 ms, a free turbine against the converter ~30 ms) are 25x longer"
transmission_input_inertia_kgm2:
  value: 0.5
  unit: "kg m^2"
  source: "chosen (not printed: the thesis neglects the transmission's inertia, sec. 3.6): turbine, transfer
    shaft and gears D, E, F, I of a 300 kW driveline; it gives the free input shaft in neutral a speed
    and is reflected into the vehicle mass in gear"
