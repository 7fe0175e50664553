"""Main-clutch hydraulic actuator of seed 000 (section 4.2, eq 10; transfer function eqs 11-13), against Fig 8.

Published figure (4.3.2): piston displacement response about 0.11 s, overshoot within 0.05 mm.
The scenario (the paper does not state it): the clutch released (tank pressure, piston on its
stop), the HSV duty steps from 0 to 50 % at t = 0 with the 20 bar supply; the piston crosses the
free travel and settles on the plates at 1.21 mm (9.9 bar, 1.7 kN on the plates).
Response time: from the step to the instant after which the displacement stays within +-5 % of its
final value (with no overshoot this is also the 95 % rise time). Margin: +-20 % of 0.11 s; the
overshoot must be <= 0.05 mm. It is held on the duty-averaged fluid model of eq (9), which is the
form the paper writes ("average flow"); with the switched valve at 50 Hz the displacement also
ripples at the PWM frequency (~0.24 mm peak-to-peak, reported), so there the period mean
(trailing 20 ms) is held to the same figure.
"""

from __future__ import annotations

import numpy as np
import pytest

from plant_models.fhev import clutch_actuator as cyl
from plant_models.fhev import hsv
from plant_models.fhev import hydraulics as hy
from plant_models.fhev.clutch_actuator import ClutchActuator
from plant_models.fhev.hydraulics import ClutchHydraulics
from plant_models.lti import step_response
from rig.errors import ConfigError

PAPER_RESPONSE_S = 0.11
PAPER_OVERSHOOT_MM = 0.05
DT = 1e-4


def duty_step(mode: str, duty: float = 50.0, t_end: float = 0.6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    m = ClutchHydraulics({"hsv.mode": mode})
    m.inputs["duty_pct"] = duty
    n = round(t_end / DT)
    x = np.empty(n)
    pc = np.empty(n)
    for k in range(n):
        m.step(k * DT, DT)
        x[k] = m.outputs["piston_position_mm"]
        pc[k] = m.outputs["cylinder_pressure_bar"]
    return DT * np.arange(1, n + 1), x, pc


def response(t: np.ndarray, x: np.ndarray, band: float = 0.05) -> tuple[float, float, float]:
    """(final value [mm], response time [s], overshoot [mm]); final = mean of the last 0.1 s."""
    final = float(np.mean(x[t > t[-1] - 0.1]))
    outside = np.nonzero(np.abs(x - final) > band * final)[0]
    return final, float(t[outside[-1] + 1]), float(max(0.0, np.max(x) - final))


def test_piston_response_time_and_overshoot() -> None:
    t, x, pc = duty_step("averaged")
    final, t_resp, overshoot = response(t, x)
    print(f"averaged eq 9: final {final:.3f} mm at {pc[-1]:.2f} bar, response {t_resp:.3f} s "
          f"(paper ~{PAPER_RESPONSE_S} s, +-20 %), overshoot {overshoot:.3f} mm (paper <= {PAPER_OVERSHOOT_MM})")
    assert final == pytest.approx(1.21, abs=0.01)
    assert t_resp == pytest.approx(PAPER_RESPONSE_S, rel=0.2), f"{t_resp:.3f} s vs paper {PAPER_RESPONSE_S} s"
    assert overshoot <= PAPER_OVERSHOOT_MM
    # the free travel is crossed first, at the return-spring pressure (~1.2-1.35 bar), then the pressure builds
    in_free = (x > 0.1) & (x < 0.9)
    assert np.all((pc[in_free] > 1.1) & (pc[in_free] < 1.5))


def test_piston_response_with_the_switched_valve() -> None:
    t, x, _ = duty_step("switched")
    w = round(0.02 / DT)  # one PWM period
    x_mean = np.convolve(x, np.ones(w) / w)[: len(x)]
    final, t_resp, overshoot = response(t, x_mean)
    ripple = float(np.ptp(x[t > t[-1] - 0.1]))
    print(f"switched 50 Hz: period-mean final {final:.3f} mm, response {t_resp:.3f} s, overshoot "
          f"{overshoot:.3f} mm; PWM ripple {ripple:.3f} mm p-p (paper ~{PAPER_RESPONSE_S} s, <= {PAPER_OVERSHOOT_MM} mm)")
    assert t_resp == pytest.approx(PAPER_RESPONSE_S, rel=0.2)
    assert overshoot <= PAPER_OVERSHOOT_MM
    assert 0.1 < ripple < 0.4


@pytest.mark.parametrize("duty", [30.0, 50.0, 70.0])
def test_linearised_tf_matches_small_duty_step(duty: float) -> None:
    """Eq (13) from the same parameters vs the nonlinear averaged model, +1 % duty step at equilibrium.

    The averaged model's duty lag (avg_lag_s) is put in series with eq (13). Margin: 3 % of the
    step's final displacement, at every instant over 0.3 s. What is left is the curvature of the
    static pressure map p_c(tau) = tau^2 / (tau^2 + (1 - tau)^2) p_s of eq (9) over the step: 2.3 % at
    30 % and 70 % (it halves with the step), 0.01 % at 50 %, its inflection point.
    """
    prm = hy.default_params().with_overrides({"hsv.mode": "averaged"}, "test")
    op, pc0 = hy.operating_point(prm, duty, 20.0)
    num, den = hy.linearised_tf(prm, duty, 20.0)
    lag = float(prm["hsv.avg_lag_s"])
    m = ClutchHydraulics(prm)
    m.x[hy.X_AVG] = duty / 100.0
    m.x[hy.X_PC] = pc0
    m.x[hy.X_XP] = op.xp
    m.inputs["duty_pct"] = duty
    for k in range(round(0.05 / DT)):  # it is an equilibrium: nothing moves
        m.step(k * DT, DT)
    x0 = m.outputs["piston_position_mm"]
    assert x0 == pytest.approx(1e3 * op.xp, abs=1e-6)
    dd = 1.0
    m.inputs["duty_pct"] = duty + dd
    n = round(0.3 / DT)
    dx = np.empty(n)
    for k in range(n):
        m.step(0.05 + k * DT, DT)
        dx[k] = m.outputs["piston_position_mm"] - x0
    t = DT * np.arange(0, n + 1, dtype=np.float64)
    den_lag = np.asarray(np.polymul(den, [lag, 1.0]), dtype=np.float64)
    lin = 1e3 * dd / 100.0 * step_response(num, den_lag, t)[1:]
    err = float(np.max(np.abs(dx - lin)) / abs(lin[-1]))
    print(f"duty {duty} %: p_c0 {pc0 / 1e5:.2f} bar, x_p0 {1e3 * op.xp:.3f} mm, poles {np.roots(den).round(1)}; "
          f"step {dx[-1] * 1e3:.2f} um nonlinear vs {lin[-1] * 1e3:.2f} um eq 13, max error {100 * err:.2f} %")
    assert err <= (0.005 if duty == 50.0 else 0.03)
    # eq (13) is third order: a slow real pole (the orifice into the pack compliance) and the
    # fast hydraulic-mechanical pair
    poles = np.roots(den)
    assert len(poles) == 3 and np.all(poles.real < 0)


def test_printed_k2_gets_the_gain_wrong() -> None:
    """The printed k2 (supply port only) roughly doubles the DC gain of eq (13) at 50 %: not used."""
    prm = hy.default_params()
    hp, cp = hy.split(prm)
    op, pc0 = hy.operating_point(prm, 50.0, 20.0)
    gains = hsv.flow_gains(hp, 0.5, pc0, 20e5)
    num, den = cyl.linearised_tf(cp, op)
    num_p, den_p = cyl.linearised_tf(cp, cyl.OperatingPoint(op.k1, gains.k2_printed, op.xp))
    ratio = (num_p[-1] / den_p[-1]) / (num[-1] / den[-1])
    assert 1.8 < ratio < 2.1


def test_free_travel_no_clutch_force_until_delta() -> None:
    """Imposed pressure ramp 0 -> 2 bar in 2 s, then 5 bar: F_c = 0 while x_p <= delta, the pack's after."""
    m = ClutchActuator({"input_mode": "pressure"})
    delta = m.params["free_travel_mm"]
    xs, fs, ps = [], [], []
    for k in range(round(2.5 / DT)):
        m.inputs["pressure_bar"] = min(1.0 * k * DT, 2.0) if k * DT < 2.0 else 5.0
        m.step(k * DT, DT)
        xs.append(m.outputs["piston_position_mm"])
        fs.append(m.outputs["clutch_force_n"])
        ps.append(m.outputs["cylinder_pressure_bar"])
    x, f, p = np.array(xs), np.array(fs), np.array(ps)
    assert np.all(f[x <= delta] == 0.0)
    assert np.all(f[x > delta + 1e-3] > 0.0)
    assert np.all(f >= 0.0)
    # lift-off at K_p x_p0 / A_p = 1.2 bar, plates touched at K_p (delta + x_p0) / A_p = 1.35 bar
    # (+ B_0 x_p' / A_p = 0.02 bar of damping at this ramp rate)
    assert p[np.argmax(x > 0.0)] == pytest.approx(1.2, abs=0.01)
    assert p[np.argmax(f > 0.0)] == pytest.approx(1.35 + 0.02, abs=0.01)
    # quasi-static at 5 bar: p A_p = K_p (x + x_p0) + F_c
    ap, kp, x0 = 20e-4, 30e3, 8e-3
    assert f[-1] == pytest.approx(p[-1] * 1e5 * ap - kp * (x[-1] * 1e-3 + x0), rel=1e-3)


def test_pressure_stays_within_tank_and_supply() -> None:
    """Both valve forms, through fills, full pressure, release by the reversing valve, HSV off."""
    for mode in ("switched", "averaged"):
        m = ClutchHydraulics({"hsv.mode": mode})
        pcs, fs = [], []
        k = 0
        for duty, rv, enable, t_s in ((100.0, 0, 1, 0.3), (0.0, 1, 1, 0.2), (70.0, 0, 1, 0.3),
                                      (30.0, 0, 1, 0.2), (100.0, 0, 1, 0.2), (60.0, 0, 0, 0.2), (40.0, 1, 1, 0.2)):
            m.inputs.update(duty_pct=duty, reversing_valve=float(rv), hsv_enable=float(enable))
            for _ in range(round(t_s / DT)):
                m.step(k * DT, DT)
                k += 1
                pcs.append(m.outputs["cylinder_pressure_bar"])
                fs.append(m.outputs["clutch_force_n"])
            if rv == 1 and duty == 0.0:  # released: tank pressure, piston home, no force
                assert m.outputs["cylinder_pressure_bar"] < 0.05
                assert m.outputs["piston_position_mm"] == 0.0 and m.outputs["clutch_force_n"] == 0.0
        supply = m.inputs["supply_pressure_bar"]
        print(f"{mode}: p_c in [{min(pcs):.3f}, {max(pcs):.3f}] bar, supply {supply} bar")
        assert min(pcs) >= 0.0
        assert max(pcs) <= supply
        assert min(fs) >= 0.0


def test_cavitation_clamp() -> None:
    """Suction from a closed cylinder (flow input -1 L/min): the pressure stops at the 0 bar clamp
    (the air/vapour void it leaves is not tracked); without the clamp (-1 bar) it falls to -1 bar."""
    m = ClutchActuator()
    m.inputs["flow_in_lpm"] = -1.0
    for k in range(round(0.1 / DT)):
        m.step(k * DT, DT)
        assert m.outputs["cylinder_pressure_bar"] >= 0.0
    assert m.outputs["cylinder_pressure_bar"] == 0.0
    m = ClutchActuator({"min_pressure_bar": -1.0})
    m.inputs["flow_in_lpm"] = -1.0
    for k in range(round(0.1 / DT)):
        m.step(k * DT, DT)
    assert m.outputs["cylinder_pressure_bar"] == pytest.approx(-1.0)


def test_flow_input_fills_the_free_travel() -> None:
    """Stand-alone with 2 L/min in: the piston crosses the 1 mm free travel at about Q / A_p."""
    m = ClutchActuator()
    m.inputs["flow_in_lpm"] = 2.0
    t_touch = None
    for k in range(round(0.2 / DT)):
        m.step(k * DT, DT)
        if t_touch is None and m.outputs["clutch_force_n"] > 0.0:
            t_touch = (k + 1) * DT
    q, ap = 2.0 / 60000.0, 20e-4
    assert t_touch == pytest.approx(1e-3 * ap / q, rel=0.05)  # 60 ms, plus the lift-off compression
    assert m.outputs["cylinder_pressure_bar"] > 1.35


def test_bad_parameters_are_one_line_errors() -> None:
    with pytest.raises(ConfigError, match=r'"input_mode" must be "flow" or "pressure", but got "volume"') as e:
        ClutchActuator({"input_mode": "volume"})
    assert "\n" not in str(e.value) and "clutch_actuator.yaml" in str(e.value)
    with pytest.raises(ConfigError, match=r'"max_travel_mm" greater than free_travel_mm 1.0, but got 0.5'):
        ClutchActuator({"max_travel_mm": 0.5})
    with pytest.raises(ConfigError, match=r'unknown parameter "cylinder.volume"'):
        ClutchHydraulics({"cylinder.volume": 1.0})
    with pytest.raises(ConfigError, match=r'"bulk_modulus_mpa" greater than or equal to 1.0, but got 0'):
        ClutchHydraulics({"cylinder.bulk_modulus_mpa": 0})
