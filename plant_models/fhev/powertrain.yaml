# FHEV powertrain plant (seed 000 Fig 9): how the components are coupled. Each component's own
# parameters are in engine.yaml, isg.yaml, hsv.yaml + clutch_actuator.yaml (hydraulics) and
# driveline.yaml; override them from a rig config with prefixed names (engine.displacement_l: 1.6).
coupling_step_s:
  value: 1.0e-4
  unit: "s"
  source: "chosen: the driveline's substep; the explicit coupling lag (one step) is 100x shorter than the clutch lock transient"
isg_substep_s:
  value: 1.0e-4
  unit: "s"
  source: "chosen for real time: the ISG's fastest modes (2500-2720 rad/s) give h|lambda| = 0.27 at 1e-4 s, well inside ODE3's stability bound 2.51; torque within 0.003 Nm of the 2e-5 s default of isg.yaml"
hydraulics_substep_s:
  value: 4.0e-5
  unit: "s"
  source: "chosen for real time: over a 0.4 s fill at 60 % duty (switched HSV, 50 Hz) the largest deviation from the 1e-5 s default is 0.023 bar of cylinder pressure, 0.0004 mm of piston and 0.002 mm of ball travel; the stiffest cylinder mode (3.4 kHz) gives h w = 0.85, inside ODE3's stability bound 2.51"
engine_substep_s:
  value: 5.0e-4
  unit: "s"
  source: "chosen for real time: the engine's fastest modes are its combustion-delay lags (tau_d/2 = 30/n s = 37 ms at 800 r/min) and the manifold filling (~0.1 s): h|lambda| <= 0.03 at 5e-4 s; advanced every 5 coupling steps with the driveline speed of that instant"
variant:
  value: dynamic
  unit: "-"
  source: "chosen: 'dynamic' = the paper's models (sections 2-4); 'static' = the traditional models of its comparison (section 6.1, Figs 12-14): engine torque map, ideal ISG, clutch without actuator dynamics"
static_map_speeds_rpm:
  value: [0, 100, 200, 400, 600, 800, 1000, 1250, 1500, 2000, 2500, 3000, 3500, 4000, 5000, 6000]
  unit: "r/min"
  source: "chosen: breakpoints of the static engine map (Fig 12), dense where the engine start happens"
static_map_throttles_deg:
  value: [0, 2, 4, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 60, 75, 90]
  unit: "deg"
  source: "chosen: breakpoints of the static engine map (Fig 12), dense at part load"
