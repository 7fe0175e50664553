"""Mean-value engine of seed 000 (section 2.1, eqs 1-5) against the paper and physical sense.

Published: "the response time of engine output torque from 0 to 64 Nm is approximately 0.28 s",
"a slight overshoot" (section 2.2); x = 0.22, tau = 0.25 s; S_i = 0.952, y_i = 0.097 (2.1).
Everything runs in simulated time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from plant_models.fhev import engine as E
from plant_models.integrators import ode3_advance, workspace
from rig.errors import ConfigError
from rig.model import load_params

PAPER_RESPONSE_S = 0.28
STEP_SPEED_RPM = 1500.0  # the step's imposed speed (engine.yaml header)


def run(m: E.Engine, seconds: float, dt: float = 1e-3, key: str | None = None) -> np.ndarray:
    """Step the model for ``seconds``; the trace of output ``key`` (one value per step)."""
    trace = []
    for k in range(round(seconds / dt)):
        m.step(k * dt, dt)
        if key is not None:
            trace.append(m.outputs[key])
    return np.array(trace)


Overrides = dict[str, object]


def engine(**overrides: object) -> E.Engine:
    return E.Engine(dict(overrides) if overrides else None)


def steady(alpha: float, speed: float, ignition: float = 1.0, over: Overrides | None = None) -> E.Engine:
    m = engine(**(over or {}))
    m.inputs.update(throttle_deg=alpha, ignition=ignition, speed_rpm=speed)
    run(m, 3.0, dt=0.02)
    return m


def throttle_for_torque(target: float, speed: float, over: Overrides | None = None) -> float:
    """Throttle angle [deg] whose steady effective torque at ``speed`` is ``target`` (bisection)."""
    lo, hi = 0.0, 90.0
    for _ in range(22):
        mid = 0.5 * (lo + hi)
        if steady(mid, speed, over=over).outputs["torque_nm"] < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def throttle_step(final_nm: float = 64.0, over: Overrides | None = None) -> dict[str, float]:
    """Throttle step at STEP_SPEED_RPM from the angle giving 0 Nm to the one giving final_nm."""
    a0 = throttle_for_torque(0.0, STEP_SPEED_RPM, over)
    a1 = throttle_for_torque(final_nm, STEP_SPEED_RPM, over)
    m = steady(a0, STEP_SPEED_RPM, over=over)
    t0_torque, map0 = m.outputs["torque_nm"], m.outputs["map_kpa"]
    m.inputs["throttle_deg"] = a1
    dt = 1e-3
    torque, lam = [], []
    for k in range(2000):
        m.step(k * dt, dt)
        torque.append(m.outputs["torque_nm"])
        lam.append(m.outputs["lambda_cyl"])
    tq = np.array(torque)
    t = dt * np.arange(1, len(tq) + 1)
    final = tq[-1]
    return {
        "a0": a0,
        "a1": a1,
        "t0_torque": t0_torque,
        "map0": map0,
        "map1": m.outputs["map_kpa"],
        "final": final,
        "t95": float(t[np.argmax(tq >= 0.95 * final)]),
        "t100": float(t[np.argmax(tq >= final)]) if tq.max() >= final else math.inf,
        "t10_90": float(t[np.argmax(tq >= 0.9 * final)] - t[np.argmax(tq >= 0.1 * final)]),
        "overshoot_pct": float(100.0 * (tq.max() - final) / final),
        "t_peak": float(t[np.argmax(tq)]),
        "lambda_min": float(min(lam)),
        "lambda_max": float(max(lam)),
    }


# --- parameters -----------------------------------------------------------------------------------


def test_published_values_are_in_the_yaml_and_packed() -> None:
    params = load_params(E.Engine.PARAMS_FILE)  # type: ignore[arg-type]
    published = {
        "film_fraction_x": 0.22,
        "film_time_constant_s": 0.25,
        "hendricks_s_i": 0.952,
        "hendricks_y_i_bar": 0.097,
    }
    for key, value in published.items():
        assert params[key] == value, key
        assert "seed 000" in params.meta(key).source
    for key in ("fmep_c0_bar", "fmep_c1_bar_per_krpm", "fmep_c2_bar_per_krpm2"):
        assert "seed 002 eq 8" in params.meta(key).source
    for key in params:
        meta = params.meta(key)
        assert meta.unit and meta.source.strip(), key
    p = E.pack(params)
    assert p[E.P_X] == 0.22
    assert p[E.P_TAUF] == 0.25
    assert p[E.P_SI] == 0.952
    assert p[E.P_YI] == pytest.approx(9700.0)  # y_i is in bar: 0.097 bar = 9.7 kPa


def test_hendricks_volumetric_efficiency_in_bar() -> None:
    """(2) with P_m eta_c = S_i P_m - y_i, P_m in bar: eta_c = 0.855 at 1 bar, air stops below 0.102 bar."""
    p = E.Engine().p
    n, pm = 2000.0, 1e5
    ideal = n * p[E.P_VE] * pm / (120.0 * p[E.P_R] * p[E.P_TM])
    assert E.port_air_flow(pm, n, p) / ideal == pytest.approx(0.952 - 0.097, abs=1e-12)
    assert E.port_air_flow(0.5e5, n, p) / (ideal / 2) == pytest.approx(0.952 - 0.097 / 0.5, abs=1e-12)
    assert E.port_air_flow(0.097 / 0.952 * 1e5 - 1.0, n, p) == 0.0


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ({"speed_mode": "dyno"}, 'parameter "speed_mode" must be "imposed" or "free", but got \'dyno\''),
        ({"displacement_l": -1.5}, 'expected parameter "displacement_l" greater than or equal to 0.05, but got -1.5'),
        (
            {"substep_s": 1e-3, "film_time_constant_s": 2e-3},
            'expected parameter "film_time_constant_s" greater than or equal to 5 substeps (0.005 s), but got 0.002',
        ),
        ({"hendricks_s_i": "0.952"}, 'parameter "hendricks_s_i" must be a finite number'),
    ],
)
def test_bad_parameters_one_line_errors(override: dict[str, object], fragment: str) -> None:
    with pytest.raises(ConfigError) as err:
        E.Engine(override)
    message = str(err.value)
    assert fragment in message
    assert "engine.yaml" in message
    assert "\n" not in message


# --- (1) throttle ---------------------------------------------------------------------------------


def test_throttle_flow_is_eq_1() -> None:
    """Eq (1) evaluated independently from the YAML values at an unchoked point."""
    params = load_params(E.Engine.PARAMS_FILE)  # type: ignore[arg-type]
    p = E.pack(params)
    k = params["kappa"]
    pam = 1e3 * params["ambient_pressure_kpa"]
    d = 1e-3 * params["throttle_diameter_mm"]
    alpha, pm = 30.0, 70e3
    pr = pm / pam
    b1 = 1.0 - math.cos(math.radians(alpha))
    b2 = math.sqrt(pr ** (2 / k) - pr ** ((k + 1) / k))
    head = math.pi / 4 * params["throttle_discharge_coeff"] * d**2 * pam * math.sqrt(2 * k / (k - 1))
    expected = head / math.sqrt(params["gas_constant"] * params["ambient_temperature_k"]) * b1 * b2
    b2_crit = math.sqrt((2 / (k + 1)) ** (2 / (k - 1)) - (2 / (k + 1)) ** ((k + 1) / (k - 1)))
    expected += 1e-3 * params["throttle_leak_gps"] * b2 / b2_crit
    assert E.throttle_flow(alpha, pm, p) == pytest.approx(expected, rel=1e-12)


def test_choked_flow_and_leak() -> None:
    """Below the critical ratio 0.528 m_at does not depend on P_m; a closed plate leaks m_at0 only."""
    p = E.Engine().p
    crit = p[E.P_PR_CRIT] * p[E.P_PAM]
    assert crit == pytest.approx(0.5283 * 101325.0, rel=1e-3)
    choked = [E.throttle_flow(20.0, pm, p) for pm in (10e3, 25e3, 40e3, 0.999 * crit)]
    assert max(choked) - min(choked) < 1e-15
    assert E.throttle_flow(20.0, 0.7 * p[E.P_PAM], p) < choked[0]  # unchoked: falls with P_m ...
    assert E.throttle_flow(20.0, p[E.P_PAM], p) == 0.0  # ... to nothing at ambient
    leak = p[E.P_MAT0]
    assert leak == pytest.approx(0.5e-3)
    for pm in (12e3, 30e3, 50e3):
        assert E.throttle_flow(0.0, pm, p) == pytest.approx(leak, rel=1e-12)
    # the same through the model: closed plate, cranked at 800 r/min -> choked, only the leak enters
    m = steady(0.0, 800.0, ignition=0.0)
    run(m, 3.0, dt=0.05)
    assert m.outputs["map_kpa"] < 0.5 * 101.325
    assert m.outputs["throttle_air_flow_gps"] == pytest.approx(0.5, rel=1e-9)
    assert m.outputs["air_flow_gps"] == pytest.approx(0.5, rel=1e-3)  # steady manifold: m_ap = m_at


# --- (4) fuel film ------------------------------------------------------------------------------


def test_fuel_film_step_uses_published_x_and_tau() -> None:
    """Injected fuel step (ignition on at a steady manifold, plain feed-forward): port fuel = (1-x) at
    once, then 1 - x exp(-t/tau) with the published x = 0.22, tau = 0.25 s (margin 0.2 % of the step)."""
    m = steady(12.0, 1500.0, ignition=0.0, over={"ecu_film_fraction_x": 0.0})
    run(m, 3.0, dt=0.05)
    m.inputs["ignition"] = 1.0
    dt = 1e-3
    injected, port = [], []
    for k in range(1500):
        m.step(k * dt, dt)
        injected.append(m.outputs["fuel_flow_gps"])
        port.append(m.outputs["port_fuel_flow_gps"])
    fi = np.array(injected)
    assert np.ptp(fi) < 1e-6 * fi[0]  # a clean step (imposed speed, the manifold does not move)
    t = dt * np.arange(1, len(fi) + 1)
    expected = fi[0] * (1.0 - 0.22 * np.exp(-t / 0.25))
    assert port[0] / fi[0] == pytest.approx(1.0 - 0.22 * math.exp(-dt / 0.25), abs=1e-6)
    assert np.max(np.abs(np.array(port) - expected)) < 2e-3 * fi[0]
    assert m.outputs["fuel_flow_gps"] == pytest.approx(m.outputs["air_flow_gps"] / 14.7, rel=1e-9)  # lambda = 1


def test_exact_wall_wetting_compensation_cancels_the_film() -> None:
    """With the ECU's estimates equal to the film (x^ = x, tau^ = tau) the port fuel is lambda = 1 always."""
    m = steady(12.0, 1500.0, over={"ecu_film_fraction_x": 0.22, "ecu_film_time_constant_s": 0.25})
    m.inputs["throttle_deg"] = 20.0
    lam = run(m, 1.0, key="lambda_cyl")
    assert np.max(np.abs(lam - 1.0)) < 1e-6


# --- unfired engine -----------------------------------------------------------------------------


@pytest.mark.parametrize("speed", [200.0, 400.0, 600.0, 800.0])
def test_unfired_cranking_drag(speed: float) -> None:
    """Throttle closed, no spark/fuel: drag 15-30 Nm at 200-800 r/min (what the ISG must overcome for a
    1.5 L engine: seed 002 eq 8 friction ~12-13.5 Nm + pumping ~8.5-10.5 Nm against 29-15 kPa MAP)."""
    m = steady(0.0, speed, ignition=0.0)
    run(m, 4.0, dt=0.05)  # the manifold pumps down slowly at 200 r/min
    out = m.outputs
    fmep_bar = 0.97 + 0.15 * speed / 1000 + 0.05 * (speed / 1000) ** 2  # seed 002 eq 8
    assert out["friction_torque_nm"] == pytest.approx(fmep_bar * 1e5 * 1.5e-3 / (4 * math.pi), rel=1e-9)
    assert 15.0 <= out["drag_torque_nm"] <= 30.0
    assert out["drag_torque_nm"] == pytest.approx(out["friction_torque_nm"] + out["pumping_torque_nm"], rel=1e-12)
    assert out["torque_nm"] == pytest.approx(-out["drag_torque_nm"], rel=1e-12)
    assert out["indicated_torque_nm"] == 0.0
    assert out["fuel_flow_gps"] == 0.0
    print(f"{speed:.0f} r/min: drag {out['drag_torque_nm']:.1f} Nm "
          f"(friction {out['friction_torque_nm']:.1f}, pumping {out['pumping_torque_nm']:.1f}), MAP {out['map_kpa']:.1f} kPa")


def test_firing_at_800_rpm_gives_positive_torque() -> None:
    """Cranked at 800 r/min (seed 000: ignition at 800 r/min), then spark + fuel on with the throttle at a
    start position of 8 deg: positive torque within 0.3 s."""
    m = steady(0.0, 800.0, ignition=0.0)
    assert m.outputs["torque_nm"] < 0.0
    m.inputs.update(ignition=1.0, throttle_deg=8.0)
    torque = run(m, 1.0, key="torque_nm")
    assert m.outputs["fuel_flow_gps"] > 0.0
    first_positive = 1e-3 * (int(np.argmax(torque > 0.0)) + 1)
    assert torque.max() > 0.0
    assert first_positive < 0.3, f"first positive torque after {first_positive:.3f} s"
    assert torque[-1] > 5.0


# --- section 2.2: throttle step ------------------------------------------------------------------


def test_throttle_step_response_matches_paper() -> None:
    """0 -> 64 Nm throttle step at 1500 r/min (imposed).

    Response time = time from the throttle step to the torque first reaching 95 % of its final 64 Nm
    (the paper's "0 to 64 Nm"; 95 % because with a slight overshoot the crossing of 100 % sits on the
    flat top and is ill-conditioned -- it is reported too). Margin +-20 %: the paper reads it off a
    30 s vehicle-test plot ("approximately"), and the engine's size is not published.
    Overshoot: > 0.5 % (visible) and < 10 % ("slight").
    """
    r = throttle_step()
    table = (
        f"paper: 0 -> 64 Nm in ~{PAPER_RESPONSE_S} s with a slight overshoot; model: "
        f"t95 {r['t95']:.3f} s, t100 {r['t100']:.3f} s, 10-90 % {r['t10_90']:.3f} s, "
        f"overshoot {r['overshoot_pct']:.2f} % at {r['t_peak']:.3f} s; throttle {r['a0']:.2f} -> {r['a1']:.2f} deg, "
        f"MAP {r['map0']:.1f} -> {r['map1']:.1f} kPa, lambda {r['lambda_min']:.3f}..{r['lambda_max']:.3f}"
    )
    print(table)
    assert r["t0_torque"] == pytest.approx(0.0, abs=0.05)
    assert r["final"] == pytest.approx(64.0, abs=0.05)
    assert abs(r["t95"] - PAPER_RESPONSE_S) <= 0.2 * PAPER_RESPONSE_S, table
    assert 0.5 < r["overshoot_pct"] < 10.0, table
    assert r["t100"] < 1.3 * PAPER_RESPONSE_S, table
    # a plausible part-throttle step: well inside the throttle range, MAP well below ambient
    assert 3.0 < r["a0"] < r["a1"] < 30.0
    assert r["map1"] < 85.0
    # the overshoot is the rich tip-in (port fuel leading the air), never leaner than stoichiometric
    assert 0.85 < r["lambda_min"] < 0.95
    assert r["lambda_max"] < 1.001


def test_without_compensation_the_film_gives_a_lean_dip_and_no_overshoot() -> None:
    """Plain lambda = 1 feed-forward on m_ap (x^ = 0): the film (x = 0.22, tau = 0.25 s) makes the tip-in
    lean and the torque creep up monotonically -- it cannot overshoot at an imposed speed."""
    r = throttle_step(over={"ecu_film_fraction_x": 0.0})
    print(f"no compensation: t95 {r['t95']:.3f} s, overshoot {r['overshoot_pct']:.2f} %, lambda max {r['lambda_max']:.3f}")
    assert r["lambda_max"] > 1.08
    assert r["lambda_min"] > 0.999
    assert r["overshoot_pct"] < 0.05
    assert r["t95"] > 1.2 * PAPER_RESPONSE_S


def test_step_response_converged_in_substep() -> None:
    """Halving the 1e-4 s substep moves the step's t95 by less than 1 ms."""
    a = {"throttle_deg": 8.14, "ignition": 1.0, "speed_rpm": STEP_SPEED_RPM}
    traces = []
    for h in (1e-4, 5e-5):
        m = engine(substep_s=h)
        m.inputs.update(a)
        run(m, 2.0, dt=0.01)
        m.inputs["throttle_deg"] = 15.62
        traces.append(run(m, 0.6, key="torque_nm"))
    assert np.max(np.abs(traces[0] - traces[1])) < 0.05


# --- steady state ---------------------------------------------------------------------------------


@pytest.mark.parametrize("speed", [2000.0, 3000.0])
def test_full_throttle_torque_and_bsfc(speed: float) -> None:
    """WOT at mid speed: torque 90-130 Nm (BMEP 7.5-11 bar, a 1.5 L two-valve engine), gross indicated
    efficiency 0.30-0.38, BSFC 240-320 g/kWh, MAP within 1 kPa of ambient, lambda 1."""
    out = steady(90.0, speed).outputs
    w = speed * math.pi / 30
    fuel_w = out["fuel_flow_gps"] * 1e-3 * 43e6
    eta_i = out["indicated_torque_nm"] * w / fuel_w
    bsfc = out["fuel_flow_gps"] * 3600.0 / (out["torque_nm"] * w * 1e-3)
    print(f"WOT {speed:.0f} r/min: {out['torque_nm']:.1f} Nm, eta_i {eta_i:.3f}, BSFC {bsfc:.0f} g/kWh")
    assert 90.0 <= out["torque_nm"] <= 130.0
    assert 0.30 <= eta_i <= 0.38
    assert 240.0 <= bsfc <= 320.0
    assert out["map_kpa"] > 100.3
    assert out["lambda_cyl"] == pytest.approx(1.0, abs=1e-4)
    assert out["torque_nm"] == pytest.approx(out["indicated_torque_nm"] - out["drag_torque_nm"], rel=1e-12)


# --- free mode: crankshaft (5) --------------------------------------------------------------------


def test_free_mode_runs_up_and_settles() -> None:
    """Free crankshaft I_e dw/dt = T_e - T_load: from 800 r/min with 10 deg throttle and 30 Nm load the
    engine runs up and settles where T_e = T_load; a load step then decelerates it at -dT / I_e."""
    m = engine(speed_mode="free", initial_speed_rpm=800.0)
    m.inputs.update(throttle_deg=10.0, ignition=1.0, load_torque_nm=30.0, speed_rpm=0.0)
    speed = run(m, 6.0, dt=0.01, key="speed_rpm")
    assert speed[-1] > 1000.0
    assert np.ptp(speed[-100:]) < 1.0  # settled
    assert m.outputs["torque_nm"] == pytest.approx(30.0, abs=0.1)
    ie = m.p[E.P_IE]
    w0 = m.x[E.X_OMEGA]
    m.inputs["load_torque_nm"] = 40.0
    m.step(6.0, 1e-3)
    assert (m.x[E.X_OMEGA] - w0) / 1e-3 == pytest.approx(-10.0 / ie, rel=0.02)


def test_free_mode_unfired_engine_does_not_turn_backwards() -> None:
    m = engine(speed_mode="free")
    m.inputs.update(ignition=0.0, load_torque_nm=0.0)
    speed = run(m, 1.0, dt=0.01, key="speed_rpm")
    assert np.all(speed == 0.0)
    assert m.outputs["torque_nm"] == pytest.approx(-0.97e5 * 1.5e-3 / (4 * math.pi), rel=1e-9)  # breakaway


def test_numba_interface() -> None:
    """The coupled-component interface of docs/PLANT_MODELS.md."""
    p = E.Engine().p
    x = E.initial_state(p)
    assert x.shape == (E.NX,)
    u = np.zeros(E.NU)
    u[E.U_THROTTLE_DEG], u[E.U_IGNITION], u[E.U_SPEED_RPM], u[E.U_SPARK_DEG], u[E.U_LAMBDA_TARGET] = 20, 1, 1500, 25, 1
    dx = np.zeros(E.NX)
    y = np.zeros(E.NY)
    E.rhs(0.0, x, u, p, dx)
    E.post_step(0.0, x, u, p)
    E.outputs(0.0, x, u, p, y)
    assert dx[E.X_PM] < 0.0  # a 1500 r/min engine pumps the ambient manifold down
    assert x[E.X_OMEGA] == pytest.approx(1500 * math.pi / 30)
    assert y[E.Y_SPEED_RPM] == pytest.approx(1500.0)
    assert y[E.Y_MAP_KPA] == pytest.approx(101.325)
    assert list(E.Engine.OUTPUTS)[: E.Y_SPEED_RPM + 1] == [
        "torque_nm", "indicated_torque_nm", "drag_torque_nm", "map_kpa", "air_flow_gps", "fuel_flow_gps", "speed_rpm",
    ]
    assert list(E.Engine.INPUTS) == [
        "throttle_deg", "ignition", "speed_rpm", "load_torque_nm", "spark_advance_deg", "lambda_target",
    ]
    assert p[E.P_SUBSTEP] == 1e-4


def test_advance_is_ode3_plus_post_step() -> None:
    """The compiled loop is ode3_advance's Bogacki-Shampine step + post_step, bit for bit (free mode,
    firing, during a transient). ode3_advance is recompiled here without its on-disk cache."""
    ode3 = njit(ode3_advance.py_func)
    m = engine(speed_mode="free", initial_speed_rpm=1200.0)
    u = np.array([18.0, 1.0, 0.0, 20.0, 25.0, 1.0])
    x1, x2 = m.x.copy(), m.x.copy()
    x1[E.X_PM] = x2[E.X_PM] = 40e3
    h = m.h
    E.advance(0.0, x1, u, m.p, h, 300, workspace(E.NX))
    w = workspace(E.NX)
    E.post_step(0.0, x2, u, m.p)
    t = 0.0
    for _ in range(300):
        t = ode3(E.rhs, t, x2, u, m.p, h, 1, w)
        E.post_step(t, x2, u, m.p)
    assert np.array_equal(x1, x2)
    assert x1[E.X_QB2] > 0.0
