"""IGV and PTS servo subsystems of seed 003 (eqs 1-34) against section VI (Figs 20-25).

Published results (VI): at the null voltage (IGV 5.5 V, PTS 3.3 V) the actuator does not move;
above it extends, below it retracts (two voltages each side, Figs 21-22 and 24-25). The paper
prints no rates, so the tests hold the model to the signs, to the growth of the rate with the
offset, and to the issue's null margin: |velocity| < 1 % of the stroke per second.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pytest

from plant_models.emfs import servo, servo_valve
from plant_models.emfs.servo import IGVServo, PTSServo, ServoSubsystem
from rig.errors import ConfigError
from rig.model import load_params

DT = 1e-3  # the rig's loop period [s]
NULL_V = {"igv": 5.5, "pts": 3.3}  # seed 003 VI.A.1 / VI.B.1
NULL_MARGIN = 0.01  # |v| < 1 % of the stroke per second (issue 5)
OFFSETS_V = (0.5, 1.0)  # two voltages above and two below the null, as Figs 21-22 / 24-25


def make(which: str, overrides: dict[str, Any] | None = None) -> ServoSubsystem:
    return ServoSubsystem.igv(overrides) if which == "igv" else ServoSubsystem.pts(overrides)


def mid_stroke(which: str) -> ServoSubsystem:
    stroke = load_params(servo.IGV_YAML if which == "igv" else servo.PTS_YAML)["stroke_mm"]
    return make(which, {"initial_position_mm": 0.5 * stroke})


def run(m: ServoSubsystem, volts: float, seconds: float, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Hold ``volts`` for ``seconds``; actuator position [mm] and velocity [mm/s] at every 1 ms step."""
    m.inputs["solenoid_voltage_v"] = volts
    n = round(seconds / DT)
    y = np.empty(n)
    v = np.empty(n)
    for k in range(n):
        m.step(t0 + k * DT, DT)
        y[k] = m.outputs["actuator_position_mm"]
        v[k] = m.outputs["actuator_velocity_mmps"]
    return y, v


@pytest.mark.parametrize("which", ["igv", "pts"])
def test_null_voltage_holds_the_actuator(which: str) -> None:
    """Disturbed (1 V above, then 1 V below the null for 0.1 s each), then back at the null: after
    0.5 s of settling the actuator drifts by less than 1 % of its stroke per second over 3 s."""
    m = mid_stroke(which)
    stroke = m.params["stroke_mm"]
    v_null = m.params["null_voltage_v"]
    assert v_null == NULL_V[which]
    run(m, v_null + 1.0, 0.1)
    run(m, v_null - 1.0, 0.1, 0.1)
    run(m, v_null, 0.5, 0.2)
    y, v = run(m, v_null, 3.0, 0.7)
    mean_v = (y[-1] - y[0]) / (len(y) * DT)
    limit = NULL_MARGIN * stroke
    print(f"{which.upper()} at the null {v_null} V: drift {mean_v:+.2e} mm/s (max |v| {np.max(np.abs(v)):.2e}) "
          f"at {y[-1]:.2f} mm; paper Fig {20 if which == 'igv' else 23}: no motion; margin {limit:.2f} mm/s")
    assert 0.2 * stroke < y[-1] < 0.8 * stroke
    assert abs(mean_v) < limit, f"{which}: {mean_v:.3g} mm/s at the null vs < {limit} mm/s"
    assert np.max(np.abs(v)) < limit
    # the valve is back at its calibrated null point
    assert m.outputs["spool_position_mm"] == pytest.approx(1e3 * m.null.spool_m, abs=1e-4)
    assert m.outputs["amplifier_pressure_bar"] == pytest.approx(m.null.amplifier_pa / 1e5, abs=1e-3)


def steady_rate(which: str, volts: float) -> float:
    """Mean actuator velocity [mm/s] over 0.1-0.3 s after a step from the null, from mid-stroke."""
    m = mid_stroke(which)
    y, _ = run(m, volts, 0.3)
    return float((y[-1] - y[99]) / (len(y) - 100) / DT)


@pytest.mark.parametrize("which", ["igv", "pts"])
def test_extends_above_and_retracts_below_the_null(which: str) -> None:
    """Figs 21-22 / 24-25: two voltages above the null extend, two below retract; the rate grows
    with the offset (at least 1.5x from 0.5 V to 1 V) and is well above the null margin (>= 5 x)."""
    stroke = load_params(servo.IGV_YAML if which == "igv" else servo.PTS_YAML)["stroke_mm"]
    v_null = NULL_V[which]
    rates = {dv: steady_rate(which, v_null + dv) for dv in (*OFFSETS_V, *(-o for o in OFFSETS_V))}
    for dv, r in rates.items():
        print(f"{which.upper()} {v_null + dv:.1f} V ({dv:+.1f} V): {r:+8.3f} mm/s ({100 * r / stroke:+6.1f} % stroke/s); "
              f"paper: {'extends' if dv > 0 else 'retracts'}")
    small, large = OFFSETS_V
    for sign in (1.0, -1.0):
        r_small, r_large = sign * rates[sign * small], sign * rates[sign * large]
        assert r_small > 5 * NULL_MARGIN * stroke, f"{which} {sign * small:+} V: {sign * r_small} mm/s"
        assert r_large > 1.5 * r_small, f"{which}: {r_large} mm/s at {sign * large:+} V vs {r_small} at {sign * small:+} V"


@pytest.mark.parametrize("which", ["igv", "pts"])
def test_end_stops_hold(which: str) -> None:
    """12 V drives the actuator onto its extended stop, 0 V onto the retracted one: it stops there,
    with the spool on its stop; the stop springs (eqs 13, 34) penetrate less than 2 um."""
    m = mid_stroke(which)
    stroke = m.params["stroke_mm"]
    xs_max = 1e3 * m.p[servo.P_XSMAX]
    lo = hi = 0.5 * stroke
    for volts, end, sign in ((12.0, stroke, 1.0), (0.0, 0.0, -1.0)):
        m.inputs["solenoid_voltage_v"] = volts
        for k in range(3000):
            m.step(k * DT, DT)
            lo, hi = min(lo, 1e3 * m.x[servo.X_Y]), max(hi, 1e3 * m.x[servo.X_Y])
        out = m.outputs
        print(f"{which.upper()} {volts:4.1f} V: position {out['actuator_position_mm']:.4f} mm (raw "
              f"{1e3 * m.x[servo.X_Y]:+.5f}), velocity {out['actuator_velocity_mmps']:+.1e} mm/s, spool "
              f"{out['spool_position_mm']:+.4f} mm, P_A {out['chamber_a_pressure_bar']:.2f} P_B "
              f"{out['chamber_b_pressure_bar']:.2f} bar, supply flow {out['supply_flow_lpm']:.3f} L/min")
        assert out["actuator_position_mm"] == pytest.approx(end, abs=1e-9)
        assert abs(1e3 * m.x[servo.X_Y] - end) < 2e-3
        assert abs(out["actuator_velocity_mmps"]) < 1e-3
        assert 0.0 <= sign * out["spool_position_mm"] - xs_max < 2e-3
    assert lo > -2e-3 and hi < stroke + 2e-3, f"stops overrun: {lo} .. {hi} mm"


def exact_segment(h: float, r: float) -> float:
    """Eq (24) with the central angle theta = 2 arccos((r - h) / r)."""
    theta = 2.0 * math.acos((r - h) / r)
    return 0.5 * r * r * (theta - math.sin(theta))


def integrated_segment(h: float, r: float, n: int = 400_000) -> float:
    """Independent: the chord width 2 sqrt(r^2 - (r - s)^2) integrated over s in [0, h] (midpoints)."""
    s = (np.arange(n) + 0.5) * (h / n)
    return float(np.sum(2.0 * np.sqrt(np.maximum(0.0, r * r - (r - s) ** 2))) * (h / n))


def test_circular_port_opening_area() -> None:
    """Eqs (21)-(25): the kernel's port area against the integrated chord width (and eq 24 itself)."""
    prm = load_params(servo.IGV_YAML)
    p = servo.pack(prm)
    r = 1e-3 * prm["port_radius_mm"]
    for frac in (1e-3, 0.01, 0.05, 0.2, 0.5, 0.9, 1.0, 1.3, 1.7, 1.99):
        h = frac * r
        a = servo_valve.port_segment_area(h, r)
        assert a == pytest.approx(integrated_segment(h, r), rel=2e-6), f"h = {frac} r_p"
        assert a == pytest.approx(exact_segment(h, r), rel=1e-8), f"h = {frac} r_p"
    assert servo_valve.port_segment_area(0.0, r) == 0.0
    assert servo_valve.port_segment_area(r, r) == pytest.approx(0.5 * math.pi * r * r, rel=1e-9)
    assert servo_valve.port_segment_area(2.5 * r, r) == pytest.approx(math.pi * r * r, rel=1e-15)
    # the printed (25), theta = arccos(...), gives the half angle: 0.285 r^2 for the half-open port
    printed = 0.5 * r * r * (math.acos(0.0) - math.sin(math.acos(0.0)))
    assert printed == pytest.approx(0.2854 * r * r, rel=1e-3)
    # (21)-(23): four ports per outlet, radial clearance pi (D_s + c) c on every port
    ds, c = 1e-3 * prm["spool_diameter_mm"], 1e-6 * prm["radial_clearance_um"]
    arc = math.pi * (ds + c) * c
    assert prm["ports_per_outlet"] == 4
    xs = 0.3 * r
    a_open = arc + 4 * exact_segment(xs, r)
    for got, want in zip(servo_valve.port_areas(xs, p), (arc, a_open, arc, a_open), strict=True):
        assert got == pytest.approx(want, rel=1e-8)
    for got, want in zip(servo_valve.port_areas(-xs, p), (a_open, arc, a_open, arc), strict=True):
        assert got == pytest.approx(want, rel=1e-8)
    # (20): C_d = C_c = pi / (pi + 2) = 0.611
    for prm_ in (prm, load_params(servo.PTS_YAML)):
        assert prm_["discharge_coefficient"] == 0.611
        assert prm_["contraction_coefficient"] == 0.611
    assert math.pi / (math.pi + 2.0) == pytest.approx(0.611, abs=5e-4)


def test_orifice_law() -> None:
    """Q = C_d A sqrt(2 dp / rho) above the laminar transition, smooth and monotonic through 0."""
    p = servo.pack(load_params(servo.IGV_YAML))
    dlam = p[servo_valve.P_DLAM]
    for dp in (dlam, 2 * dlam, 1e5, 9e5):
        assert servo_valve.orifice(dp, p) == pytest.approx(math.sqrt(dp), rel=1e-15)
        assert servo_valve.orifice(-dp, p) == pytest.approx(-math.sqrt(dp), rel=1e-15)
    dps = np.linspace(-2 * dlam, 2 * dlam, 4001)
    s = np.array([servo_valve.orifice(float(d), p) for d in dps])
    assert np.all(np.diff(s) > 0.0)
    eps = 1e-6 * dlam  # equal slope at the joint
    inner = (servo_valve.orifice(dlam, p) - servo_valve.orifice(dlam - eps, p)) / eps
    assert inner == pytest.approx(0.5 / math.sqrt(dlam), rel=1e-5)
    for s_ in (0.3, 3.0, 300.0, -30.0):
        assert servo_valve.orifice(servo_valve.orifice_dp(s_, p), p) == pytest.approx(s_, rel=1e-12)


def test_igv_and_pts_share_the_solenoid_and_valve() -> None:
    """Seed 003 III.B: the subsystems differ in the actuator (and so the null) only."""
    igv, pts = load_params(servo.IGV_YAML), load_params(servo.PTS_YAML)
    assert set(igv) == set(pts)
    differ = {k for k in igv if igv[k] != pts[k]}
    actuator_keys = {"bore_diameter_mm", "rod_diameter_mm", "stroke_mm", "cap_dead_volume_cm3",
                     "rod_dead_volume_cm3", "piston_mass_kg", "piston_damping_ns_per_m", "stop_damping_ns_per_m"}
    assert differ <= actuator_keys | {"null_voltage_v"}, differ - actuator_keys
    assert {"bore_diameter_mm", "rod_diameter_mm", "stroke_mm", "null_voltage_v"} <= differ
    assert igv["supply_pressure_bar"] == 9.0 and igv["substep_s"] == 1e-5  # seed 003 III.A, IV.B


def test_null_calibration() -> None:
    """The calibrated null is a steady state of the kernel, the spool near centre, the preload the only
    difference between the two valves; the amplifier's follow-up keeps the gap (spool tracks core)."""
    for which, cls in (("igv", IGVServo), ("pts", PTSServo)):
        m: ServoSubsystem = cls()
        n = m.null
        dx = np.zeros(servo.NX)
        servo.rhs(0.0, m.x, m.u, m.p, dx)
        scale = np.array([1.0, 1.0, 1.0, 1e5, 1.0, 1.0, 1e5, 1e5, 1e5, 1.0, 1.0])  # per s
        assert np.max(np.abs(dx / scale)) < 1e-3, dx
        print(f"{which.upper()} null {n.voltage_v} V: spring preload x_c0 {1e3 * n.preload_m:.3f} mm, core "
              f"{1e3 * n.core_m:.3f} mm, spool {1e3 * n.spool_m:+.4f} mm, gap {1e3 * n.gap_m:.4f} mm, P_v "
              f"{n.amplifier_pa / 1e5:.3f}, P_x {n.outlet_pa / 1e5:.3f}, P_A {n.cap_pa / 1e5:.3f}, P_B "
              f"{n.rod_pa / 1e5:.3f} bar, quiescent supply flow {servo.supply_flow_at_null(m):.3f} L/min")
        assert abs(n.spool_m) < 0.05 * m.p[servo.P_XSMAX]
        assert m.outputs["coil_current_a"] == pytest.approx(n.voltage_v / m.params["coil_resistance_ohm"])
        assert m.inputs["solenoid_voltage_v"] == n.voltage_v and m.inputs["supply_pressure_bar"] == 9.0
    igv, pts = IGVServo(), PTSServo()
    assert igv.null.gap_m == pytest.approx(pts.null.gap_m, rel=1e-3)
    # the preloads differ by the magnetic force of the 2.2 V between the nulls (eq 4 at rest)
    prm = igv.params
    k_si, r, k_c = prm["force_gain_n_per_a"], prm["coil_resistance_ohm"], 1e3 * prm["core_spring_n_per_mm"]
    a_sc = 0.25 * math.pi * (1e-3 * prm["core_jet_diameter_mm"]) ** 2
    df = k_si * (5.5 - 3.3) / r + (igv.null.amplifier_pa - pts.null.amplifier_pa) * a_sc
    dpre = igv.null.preload_m - pts.null.preload_m
    assert dpre == pytest.approx(df / k_c - (igv.null.core_m - pts.null.core_m), rel=1e-9)
    # follow-up: the spool moves with the core, the gap stays within 10 % of the null gap
    m = mid_stroke("igv")
    for dv in (-1.5, -0.75, 0.75, 1.5):
        run(m, 5.5 + dv, 0.05)
        dxs = m.outputs["spool_position_mm"] - 1e3 * igv.null.spool_m
        dxc = m.outputs["core_position_mm"] - 1e3 * igv.null.core_m
        assert dxs == pytest.approx(dxc, rel=0.15), f"{dv:+} V: spool {dxs} mm, core {dxc} mm"


@pytest.mark.parametrize("which", ["igv", "pts"])
def test_null_moves_with_supply_and_load(which: str) -> None:
    """servo.null_voltage: the calibrated valve holds the actuator at another supply pressure or
    under a load at the voltage it gives (drift < 1 % stroke/s); the null falls as the supply rises."""
    m = mid_stroke(which)
    v_null = m.params["null_voltage_v"]
    assert servo.null_voltage(m.p, 9e5) == pytest.approx(v_null, abs=1e-9)
    lo, hi = servo.null_voltage(m.p, 8e5), servo.null_voltage(m.p, 10e5)
    assert lo > v_null > hi
    for supply_bar, load_n in ((10.0, 0.0), (8.0, 0.0), (9.0, 300.0), (9.0, -300.0)):
        m.reset()
        volts = servo.null_voltage(m.p, 1e5 * supply_bar, 0.0, load_n)
        m.inputs.update(supply_pressure_bar=supply_bar, load_force_n=load_n)
        run(m, volts, 0.3)
        y, _ = run(m, volts, 1.0, 0.3)
        drift = (y[-1] - y[0]) / (len(y) * DT)
        print(f"{which.upper()} {supply_bar:4.1f} bar, load {load_n:+6.0f} N: null {volts:.4f} V "
              f"({volts - v_null:+.4f} V), drift {drift:+.1e} mm/s")
        assert abs(drift) < NULL_MARGIN * m.params["stroke_mm"]


def test_constructors_and_one_line_errors() -> None:
    assert ServoSubsystem().params["null_voltage_v"] == 5.5
    assert ServoSubsystem(servo.PTS_YAML).params["null_voltage_v"] == 3.3
    assert PTSServo().params["stroke_mm"] == ServoSubsystem.pts().params["stroke_mm"] == 45.0
    assert IGVServo().params["stroke_mm"] == 60.0
    with pytest.raises(ConfigError, match=r"no null at 0.5 V: the core spring would need a preload") as e:
        ServoSubsystem.pts({"null_voltage_v": 0.5})
    assert "\n" not in str(e.value) and "pts.yaml" in str(e.value)
    with pytest.raises(ConfigError, match=r'"rod_diameter_mm" less than bore_diameter_mm 32.0, but got 40'):
        ServoSubsystem.igv({"rod_diameter_mm": 40.0})


def test_advance_is_ode3_substeps() -> None:
    """The register-based advance is bit-identical to ode3_substeps on rhs (extending, on a stop, unloaded supply)."""
    p = servo.pack(load_params(servo.PTS_YAML))
    w = np.zeros((5, servo.NX))
    for u in ([4.3, 9.0, 0.0, 0.0], [12.0, 9.0, 0.5, 200.0], [0.0, 9.0, 0.0, -100.0], [3.3, 0.0, 0.0, 0.0]):
        ua = np.array(u)
        xa = servo.initial_state(p)
        xa[servo.X_Y] = 0.02
        xb = xa.copy()
        for _ in range(50):
            ta = servo.advance(0.0, xa, ua, p, 1e-5, 1000, w)
            tb = servo.advance_reference(0.0, xb, ua, p, 1e-5, 1000, w)
        assert ta == tb
        assert np.array_equal(xa, xb), (u, xa - xb)


def test_per_substep_cost() -> None:
    """Printed, not asserted (wall-clock): the compiled advance and the Model step at the rig's 1 ms."""
    m = mid_stroke("igv")
    m.inputs["solenoid_voltage_v"] = 6.0
    m.step(0.0, DT)
    best = math.inf
    for _ in range(10):
        t0 = time.perf_counter()
        servo.advance(0.0, m.x, m.u, m.p, 1e-5, 20_000, m.w)
        best = min(best, (time.perf_counter() - t0) / 20_000)
    ref = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        servo.advance_reference(0.0, m.x, m.u, m.p, 1e-5, 20_000, m.w)
        ref = min(ref, (time.perf_counter() - t0) / 20_000)
    step = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for k in range(200):
            m.step(k * DT, DT)
        step = min(step, (time.perf_counter() - t0) / 200)
    print(f"servo substep {1e6 * best:.3f} us (ode3_substeps on rhs: {1e6 * ref:.3f} us); "
          f"ServoSubsystem.step(1 ms) {1e6 * step:.1f} us = {1e-3 / step:.0f}x real time")
