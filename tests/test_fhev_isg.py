"""ISG of seed 000 (PMSM, eq 6, with its torque-controlled inverter), in simulated time.

Published figure (seed 000 sec. 3.2, figs 3-4): the ISG torque follows an up or down torque step
with a response time of about 25 ms in simulation (within 30 ms on the bench), torque accuracy
K = T / T_target above 96 %. Response time here is the time from the step command to the torque
first reaching 90 % of the step (t90), held to 25 ms +- 20 % (the paper gives "approximately",
read off a plot; the bench's 30 ms is the upper end). The rest holds the model to its equations:
the envelope, the voltage and current limits, eq 6 itself, enable and generating.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from plant_models.fhev import isg
from plant_models.integrators import ode3_advance, workspace
from rig.errors import ConfigError

PAPER_RESPONSE_S = 0.025  # seed 000 sec. 3.2, simulation (fig 3)
BENCH_RESPONSE_S = 0.030  # seed 000 sec. 3.2, bench test (fig 4)
PAPER_ACCURACY = 0.96  # K above 96 %
DT = 1e-4  # output sampling of the tests [s]


def make(speed_rpm: float, torque_nm: float = 0.0, udc: float = 300.0, **over: object) -> isg.ISG:
    m = isg.ISG(dict(over) if over else None)
    m.inputs.update(speed_rpm=speed_rpm, torque_request_nm=torque_nm, dc_voltage_v=udc)
    m.reset()
    return m


def run(m: isg.ISG, t_end: float, t0: float = 0.0) -> dict[str, np.ndarray]:
    """Step for t_end [s]; every output sampled at DT, and |i| and |u| at every sample."""
    rec: dict[str, list[float]] = {k: [] for k in m.outputs}
    for k in range(round(t_end / DT)):
        m.step(t0 + k * DT, DT)
        for name, v in m.outputs.items():
            rec[name].append(v)
    out = {k: np.array(v) for k, v in rec.items()}
    out["t"] = DT * np.arange(1, len(out["torque_nm"]) + 1)
    out["i_abs"] = np.hypot(out["id_a"], out["iq_a"])
    return out


def envelope(n_rpm: float) -> float:
    """The rated envelope of isg.yaml, written out: 180 Nm to 2000 r/min, 37.7 kW, 0 at 6500 r/min."""
    n = abs(n_rpm)
    if n <= 2000.0:
        return 180.0
    if n <= 6000.0:
        return 180.0 * 2000.0 / n
    return max(0.0, 60.0 * (6500.0 - n) / 500.0)


def brute_force_max_torque(lam: float, imax: float = 280.0) -> float:
    """Largest eq-6 torque over a polar grid of the current disc with flux <= lam [Wb]."""
    ld, lq, psi, k = 0.27e-3, 0.65e-3, 0.076, 6.0
    mag, ang = np.meshgrid(np.linspace(0.0, imax, 561), np.linspace(math.pi / 2, math.pi, 4001))
    i_d, i_q = mag * np.cos(ang), mag * np.sin(ang)
    ok = np.hypot(ld * i_d + psi, lq * i_q) <= lam
    if not ok.any():
        return 0.0
    return float((k * i_q * (psi + (ld - lq) * i_d))[ok].max())


def response_time(t: np.ndarray, torque: np.ndarray, start: float, target: float) -> float:
    """Time from the command to the torque first crossing start + 90 % of the step."""
    level = start + 0.9 * (target - start)
    crossed = torque >= level if target > start else torque <= level
    assert crossed.any(), f"torque never reached 90 % of the step {start} -> {target} Nm"
    return float(t[np.argmax(crossed)])


@pytest.mark.parametrize(
    ("speed", "start", "target"),
    [(1000.0, 0.0, 100.0), (1000.0, 100.0, 0.0), (1000.0, 0.0, -100.0), (4000.0, 0.0, 80.0), (4000.0, 80.0, 20.0)],
)
def test_torque_step_response_and_accuracy(speed: float, start: float, target: float) -> None:
    """Up and down steps, below and above base speed (4000 r/min runs in field weakening)."""
    m = make(speed, start)
    run(m, 0.15)  # settle at the initial torque
    m.inputs["torque_request_nm"] = target
    r = run(m, 0.1)
    t90 = response_time(r["t"], r["torque_nm"], start, target)
    settled = r["torque_nm"][r["t"] >= 0.08]
    # K = T / T_target as in the paper; for a zero target, the residual relative to the step
    scale = abs(target) if target != 0.0 else abs(target - start)
    k_min = 1.0 - float(np.max(np.abs(settled - target))) / scale
    print(
        f"{speed:.0f} r/min {start:+.0f} -> {target:+.0f} Nm: t90 model {1e3 * t90:.2f} ms, "
        f"paper ~{1e3 * PAPER_RESPONSE_S:.0f} ms (sim), <{1e3 * BENCH_RESPONSE_S:.0f} ms (bench); "
        f"accuracy K model {100 * k_min:.3f} %, paper > {100 * PAPER_ACCURACY:.0f} %"
    )
    assert t90 == pytest.approx(PAPER_RESPONSE_S, rel=0.2), f"t90 {t90} s vs paper {PAPER_RESPONSE_S} s"
    assert k_min > PAPER_ACCURACY, f"accuracy {k_min} vs paper {PAPER_ACCURACY}"
    overshoot = float(np.max(np.abs(r["torque_nm"] - start)) - abs(target - start))
    assert overshoot < 0.01 * abs(target - start)  # the filtered reference gives none


def test_current_loop_alone_is_fast() -> None:
    """Without the reference filter the torque reaches 90 % in ~1 ms: the 25 ms is the filter's."""
    m = make(1000.0, 0.0, torque_filter_tau_s=4e-5)
    m.inputs["torque_request_nm"] = 100.0
    r = run(m, 0.01)
    t90 = response_time(r["t"], r["torque_nm"], 0.0, 100.0)
    print(f"bare current loop t90 {1e3 * t90:.2f} ms")
    assert t90 < 1.5e-3


@pytest.mark.parametrize(
    ("speed", "demand"),
    [(500.0, 250.0), (1000.0, 100.0), (2000.0, 200.0), (3000.0, 200.0), (4000.0, -200.0),
     (5000.0, 200.0), (6000.0, 200.0), (6300.0, 200.0), (7000.0, 50.0), (-3000.0, 200.0)],
)
def test_envelope_voltage_and_current_limits(speed: float, demand: float) -> None:
    """At nominal DC voltage the torque is min(|demand|, envelope) with the demand's sign."""
    m = make(speed, 0.0)
    run(m, 0.05)  # field weakening already holds the back-EMF at zero torque
    m.inputs["torque_request_nm"] = demand
    r = run(m, 0.15)
    env = envelope(speed)
    expect = math.copysign(min(abs(demand), env), demand)
    umax = 300.0 / math.sqrt(3.0)
    print(
        f"{speed:.0f} r/min, demand {demand:.0f} Nm: torque {r['torque_nm'][-1]:.2f} Nm, "
        f"available {r['torque_available_nm'][-1]:.2f} (envelope {env:.2f}), |u| max {np.max(r['voltage_magnitude_v']):.1f} V "
        f"of {umax:.1f}, |i| max {np.max(r['i_abs']):.1f} A of 280"
    )
    assert r["torque_available_nm"][-1] == pytest.approx(env, abs=1e-9)
    assert r["torque_nm"][-1] == pytest.approx(expect, abs=2e-3 * 180.0)
    assert np.all(r["voltage_magnitude_v"] <= umax * (1.0 + 1e-12))
    assert np.max(r["voltage_magnitude_v"][-100:]) <= 0.92 * umax  # steady state inside the budget
    assert np.all(r["i_abs"] <= 280.0 * 1.01)


@pytest.mark.parametrize(("speed", "udc"), [(2000.0, 200.0), (3000.0, 150.0), (6000.0, 150.0)])
def test_weak_dc_link_limits_torque(speed: float, udc: float) -> None:
    """Below nominal DC voltage the voltage ellipse, not the envelope, sets the available torque."""
    m = make(speed, 0.0, udc)
    run(m, 0.05)
    m.inputs["torque_request_nm"] = 200.0
    r = run(m, 0.15)
    lam = (0.92 * udc / math.sqrt(3.0) - 0.016 * 280.0) / (4.0 * speed * math.pi / 30.0)
    bf = brute_force_max_torque(lam)
    print(f"{speed:.0f} r/min at {udc:.0f} V: available {r['torque_available_nm'][-1]:.2f} Nm "
          f"(brute force {bf:.2f}, envelope {envelope(speed):.2f}), torque {r['torque_nm'][-1]:.2f}")
    assert bf < envelope(speed)
    assert r["torque_available_nm"][-1] == pytest.approx(bf, rel=2e-3)
    assert r["torque_nm"][-1] == pytest.approx(r["torque_available_nm"][-1], rel=1e-3)
    assert np.all(r["voltage_magnitude_v"] <= udc / math.sqrt(3.0) * (1.0 + 1e-12))
    assert np.all(r["i_abs"] <= 280.0 * 1.01)


def test_dc_voltage_dip_without_windup() -> None:
    """The DC link drops 300 -> 150 V under load and comes back: torque limited, then restored fast."""
    m = make(3000.0, 110.0)
    run(m, 0.15)
    m.inputs["dc_voltage_v"] = 150.0
    dip = run(m, 0.05)
    assert np.all(dip["voltage_magnitude_v"] <= 150.0 / math.sqrt(3.0) * (1.0 + 1e-12))
    assert dip["torque_nm"][-1] == pytest.approx(dip["torque_available_nm"][-1], rel=1e-3)
    assert dip["torque_nm"][-1] < 100.0
    m.inputs["dc_voltage_v"] = 300.0
    back = run(m, 0.1)
    assert np.max(back["torque_nm"]) < 110.0 * 1.01  # no wound-up integrator kick
    assert back["torque_nm"][-1] == pytest.approx(110.0, rel=1e-3)


def test_voltage_limited_torque_matches_brute_force() -> None:
    """The circle/ellipse intersection is the true optimum (no MTPV region inside i_max)."""
    p = isg.ISG().p
    for lam in np.linspace(0.002, 0.2, 34):
        an = isg.voltage_limited_torque(lam, p)
        bf = brute_force_max_torque(float(lam))
        assert an == pytest.approx(bf, abs=0.3), f"flux {lam:.4f} Wb: closed form {an} vs grid {bf}"


def test_torque_equation_6_and_reluctance_sign() -> None:
    m = make(1500.0, 150.0)
    r = run(m, 0.15)
    i_d, i_q = r["id_a"][-1], r["iq_a"][-1]
    ld, lq, psi, pp = 0.27e-3, 0.65e-3, 0.076, 4
    magnet = 1.5 * pp * psi * i_q
    reluctance = 1.5 * pp * (ld - lq) * i_d * i_q
    assert r["torque_nm"][-1] == pytest.approx(magnet + reluctance, rel=1e-12)
    assert i_d < 0.0 and reluctance > 0.0  # L_d < L_q: negative i_d adds torque
    print(f"150 Nm: i_d {i_d:.1f} A, i_q {i_q:.1f} A, reluctance share {100 * reluctance / (magnet + reluctance):.1f} %")
    # MTPA: no other current angle at this current magnitude gives more torque
    mag = math.hypot(i_d, i_q)
    ang = np.linspace(math.pi / 2, math.pi, 20001)
    best = np.max(1.5 * pp * mag * np.sin(ang) * (psi + (ld - lq) * mag * np.cos(ang)))
    assert r["torque_nm"][-1] == pytest.approx(best, rel=1e-6)


def test_enable_zero_gives_zero_torque() -> None:
    m = make(2000.0, 120.0)
    run(m, 0.1)
    m.inputs["enable"] = 0.0
    r = run(m, 0.02)
    for name in ("torque_nm", "id_a", "iq_a", "electrical_power_w", "voltage_magnitude_v", "torque_reference_nm"):
        assert np.all(r[name] == 0.0), name
    assert r["torque_available_nm"][-1] == pytest.approx(180.0)  # still reported for the VCU
    m.inputs["enable"] = 1.0
    again = run(m, 0.1)
    t90 = response_time(again["t"], again["torque_nm"], 0.0, 120.0)
    assert t90 == pytest.approx(PAPER_RESPONSE_S, rel=0.2)  # restarts from zero through the filter


@pytest.mark.parametrize(("speed", "demand"), [(2000.0, -100.0), (5000.0, -70.0), (-3000.0, 100.0)])
def test_generating_gives_negative_electrical_power(speed: float, demand: float) -> None:
    m = make(speed, demand)
    r = run(m, 0.15)
    w = speed * math.pi / 30.0
    mech = r["torque_nm"][-1] * w
    assert r["torque_nm"][-1] == pytest.approx(demand, rel=1e-3)
    assert mech < 0.0
    assert r["electrical_power_w"][-1] < 0.0
    # DC power = air-gap power + copper loss (ideal inverter, no iron loss)
    assert r["electrical_power_w"][-1] == pytest.approx(mech + r["copper_loss_w"][-1], rel=1e-4)
    print(f"{speed:.0f} r/min {demand:.0f} Nm: P_dc {r['electrical_power_w'][-1] / 1e3:.2f} kW, "
          f"mech {mech / 1e3:.2f} kW, copper {r['copper_loss_w'][-1]:.0f} W")


def test_free_speed_mode() -> None:
    """speed_mode free: eq 6's mechanical part, J dw/dt = M_m - M_load - b w."""
    m = isg.ISG({"speed_mode": "free"})
    m.inputs.update(torque_request_nm=50.0, load_torque_nm=10.0)
    m.reset()
    r = run(m, 0.3)
    w = r["speed_rpm"] * math.pi / 30.0
    # integrate the mechanical equation on the model's own torque and compare
    acc = (r["torque_nm"] - 10.0 - 0.003 * w) / 0.05
    w_check = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * DT)])
    assert w[-1] == pytest.approx(w_check[-1] + w[0], rel=2e-3)
    assert r["speed_rpm"][-1] > 0.0
    m.inputs["load_torque_nm"] = 50.0 - 0.003 * w[-1]  # balance: speed holds
    held = run(m, 0.1, t0=0.3)
    assert held["speed_rpm"][-1] == pytest.approx(r["speed_rpm"][-1], rel=1e-3)


def test_substep_is_stable_for_ode3() -> None:
    """Eigenvalues of the linearised kernel x substep inside ODE3's stability region, incl. top speed."""
    p = isg.ISG().p
    h = p[isg.P_SUBSTEP]
    for speed, torque in ((0.0, 100.0), (1000.0, 100.0), (4000.0, 90.0), (6500.0, 0.0)):
        m = make(speed, torque)
        run(m, 0.1)
        x0, u = m.x.copy(), m.u.copy()
        jac = np.zeros((isg.NX, isg.NX))
        f0, f1 = np.zeros(isg.NX), np.zeros(isg.NX)
        isg.rhs(0.0, x0, u, p, f0)
        for j in range(isg.NX):
            xp = x0.copy()
            dxj = 1e-6 * max(1.0, abs(x0[j]))
            xp[j] += dxj
            isg.rhs(0.0, xp, u, p, f1)
            jac[:, j] = (f1 - f0) / dxj
        z = np.linalg.eigvals(jac) * h
        amp = np.abs(1 + z + z**2 / 2 + z**3 / 6)
        assert np.all(amp <= 1.0 + 1e-9), f"{speed} r/min: h*lambda {z}"
        assert np.max(np.abs(z)) < 0.1


def test_compiled_loop_is_ode3_then_post_step() -> None:
    """isg.advance is bit-identical to integrators.ode3_advance(rhs) followed by post_step.

    The reference runs ode3_advance's Python source (``py_func``) on the compiled kernels: calling
    the cached compiled ode3_advance with a kernel would add an entry keyed by a dispatcher type
    to its on-disk cache index, which numba cannot load back in another process.
    """
    m = make(3500.0, 80.0)
    p, u = m.p, m.u.copy()
    x1 = isg.initial_state(p)
    x2 = x1.copy()
    h = p[isg.P_SUBSTEP]
    isg.advance(0.0, x1, u, p, h, 500, workspace(isg.NX))
    w, t = workspace(isg.NX), 0.0
    for _ in range(500):
        t = ode3_advance.py_func(isg.rhs, t, x2, u, p, h, 1, w)
        isg.post_step(t, x2, u, p)
    assert np.array_equal(x1, x2)


def test_reference_task_is_sampled_at_10_khz() -> None:
    """Current references change only once per reference_period_s, whatever t the caller starts at."""
    for t0 in (0.0, 12.345):
        m = make(1000.0, 100.0)
        h = m.h
        refs = []
        for k in range(200):
            m.step(t0 + k * h, h)
            refs.append(m.x[isg.X_IQREF])
        changes = np.flatnonzero(np.diff(refs)) + 1
        assert len(changes) > 30  # the torque reference is ramping all the time
        assert np.all(np.diff(changes) == 5), changes  # 1e-4 s / 2e-5 s
    # a composite at a finer substep samples on the same 0.1 ms grid
    x = isg.initial_state(m.p)
    u = np.array([100.0, 1000.0, 1.0, 300.0, 0.0])
    refs = []
    for k in range(100):
        isg.advance(k * 1e-5, x, u, m.p, 1e-5, 1, m.w)
        refs.append(x[isg.X_IQREF])
    assert np.all(np.diff(np.flatnonzero(np.diff(refs)) + 1) == 10)


def test_interface_names() -> None:
    m = isg.ISG()
    assert set(m.INPUTS) == {"torque_request_nm", "speed_rpm", "enable", "dc_voltage_v", "load_torque_nm"}
    assert {"torque_nm", "speed_rpm", "id_a", "iq_a", "torque_available_nm", "electrical_power_w",
            "voltage_magnitude_v"} <= set(m.OUTPUTS)
    assert m.inputs["dc_voltage_v"] == 300.0  # from dc_voltage_nominal_v
    assert (len(m.x), len(isg.INPUT_INDEX), len(isg.OUTPUT_INDEX)) == (isg.NX, isg.NU, isg.NY)
    assert set(m.states()) == set(isg.STATE_NAMES)


@pytest.mark.parametrize(
    ("over", "words"),
    [
        ({"speed_mode": "spinning"}, ['"speed_mode"', "imposed", "spinning"]),
        ({"q_inductance_h": 0.1e-3}, ['"q_inductance_h"', "0.00027", "0.0001"]),
        ({"current_max_a": 400.0}, ['"current_max_a"', "281.5", "400"]),
        ({"current_loop_bandwidth_rad_s": 50000.0}, ['"current_loop_bandwidth_rad_s"', "0.5", "1"]),
        ({"pole_pairs": 3.5}, ['"pole_pairs"', "integer", "3.5"]),
    ],
)
def test_bad_parameters_one_line_errors(over: dict[str, object], words: list[str]) -> None:
    with pytest.raises(ConfigError) as exc:
        isg.ISG(over)
    msg = str(exc.value)
    assert "\n" not in msg and "isg.yaml" in msg
    for w in words:
        assert w in msg, msg


def test_per_substep_cost() -> None:
    """Wall-clock cost of one substep (ODE3 + post_step), printed only."""
    for speed, torque in ((1000.0, 100.0), (4000.0, 80.0)):
        m = make(speed, torque)
        run(m, 0.05)
        n = 50_000
        isg.advance(0.0, m.x, m.u, m.p, m.h, 10, m.w)  # compiled already
        t0 = time.perf_counter()
        isg.advance(0.0, m.x, m.u, m.p, m.h, n, m.w)
        cost = (time.perf_counter() - t0) / n
        region = "MTPA" if speed < 2000.0 else "field weakening"
        print(f"per-substep cost at {speed:.0f} r/min ({region}): {1e6 * cost:.3f} us "
              f"({m.h / cost:.0f}x real time alone)")
