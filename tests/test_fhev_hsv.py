"""PWM high-speed solenoid valve of seed 000 (section 4.1, eqs 7-9), against its Fig 7.

Published figure (4.3.1): at 60 % duty and a 14 V pulsed supply the opening time is about equal to
the closing time, about 4 ms. Definitions used here (the paper gives none):
- opening time: from the PWM on-edge (coil voltage 0 -> 14 V) to the ball reaching its full travel
  (resting on the recycle seat, supply port fully open);
- closing time: from the PWM off-edge (14 V -> 0) to the ball back on its supply seat.
Margin: +-25 % of 4 ms for each, and |t_open - t_close| within the same 1 ms: the paper reads both
off a plot and only says "approximately equal (4 ms)".
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_models.fhev import hsv
from plant_models.fhev.hydraulics import ClutchHydraulics
from rig.errors import ConfigError
from rig.model import load_params

PAPER_T_MS = 4.0
H = 1e-5


def run_hsv(duty: float, t_end: float, overrides: dict[str, object] | None = None,
            load_bar: float = 10.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, hsv.HSV]:
    """Times [s], ball position [mm], coil current [A], sampled every substep."""
    m = hsv.HSV(overrides)
    m.inputs.update(duty_pct=duty, supply_voltage_v=14.0, load_pressure_bar=load_bar)
    n = round(t_end / H)
    t = np.empty(n)
    x = np.empty(n)
    i = np.empty(n)
    for k in range(n):
        m.step(k * H, H)
        t[k] = (k + 1) * H
        x[k] = m.outputs["ball_position_mm"]
        i[k] = m.outputs["coil_current_a"]
    return t, x, i, m


def open_close_times(t: np.ndarray, x: np.ndarray, duty: float, f: float, x_max_mm: float,
                     periods: range) -> list[tuple[float, float]]:
    out = []
    for k in periods:
        t_on = k / f
        t_off = t_on + duty / 100.0 / f
        seg = (t >= t_on) & (t < t_on + 1.0 / f)
        ts, xs = t[seg], x[seg]
        opened = xs >= x_max_mm
        closed = (ts > t_off) & (xs <= 0.0)
        assert opened.any() and closed.any(), f"period {k}: the ball did not complete its stroke"
        out.append((float(ts[np.argmax(opened)] - t_on), float(ts[np.argmax(closed)] - t_off)))
    return out


def test_reluctance_current_and_force_at_a_point() -> None:
    """Eq (7) at x_s = 0.1 mm, Phi = 60 uWb, from the YAML values directly."""
    prm = load_params(hsv.HSV.PARAMS_FILE)  # type: ignore[arg-type]
    p = hsv.pack(prm)
    mu0 = 4e-7 * math.pi
    area = prm["pole_area_mm2"] * 1e-6
    xs, phi = 0.1e-3, 60e-6
    r_delta = (prm["max_air_gap_mm"] * 1e-3 - xs + prm["series_air_gap_mm"] * 1e-3) / (mu0 * area)
    r_iron = prm["iron_path_length_mm"] * 1e-3 / (mu0 * prm["iron_relative_permeability"] * area)
    assert hsv.air_gap_reluctance(xs, p) == pytest.approx(r_delta, rel=1e-12)
    assert r_delta == pytest.approx(3.183e6, rel=1e-3)  # 0.4 mm of air over 100 mm^2
    # N i = Phi R_delta + H_m L_m, H_m L_m = B_m L_m / (mu0 mu_r) with B_m = Phi / A
    h_l = (phi / area) * prm["iron_path_length_mm"] * 1e-3 / (mu0 * prm["iron_relative_permeability"])
    assert hsv.coil_current(phi, xs, p) == pytest.approx((phi * r_delta + h_l) / prm["coil_turns"], rel=1e-12)
    assert h_l == pytest.approx(phi * r_iron, rel=1e-12)
    force = hsv.magnetic_force(phi, p)
    assert force == pytest.approx(phi**2 / (2 * mu0 * area), rel=1e-12)
    assert force == pytest.approx(14.32, rel=1e-3)  # B = 0.6 T over 1 cm^2


def test_opening_and_closing_times_at_60_percent_duty() -> None:
    t, x, i, m = run_hsv(60.0, 0.1)
    f = m.params["pwm_frequency_hz"]
    times = open_close_times(t, x, 60.0, f, 1e3 * m.p[hsv.P_XMAX], range(1, 5))
    t_open = 1e3 * float(np.mean([a for a, _ in times]))
    t_close = 1e3 * float(np.mean([b for _, b in times]))
    print(f"HSV 60 % duty, 14 V, {f:.0f} Hz: opening {t_open:.2f} ms, closing {t_close:.2f} ms "
          f"(paper Fig 7: ~{PAPER_T_MS} ms each; margin +-25 %)")
    for col in zip(*times, strict=True):  # periodic from the second period on
        assert max(col) - min(col) < 2e-5
    assert t_open == pytest.approx(PAPER_T_MS, rel=0.25), f"opening {t_open:.2f} ms vs paper {PAPER_T_MS} ms"
    assert t_close == pytest.approx(PAPER_T_MS, rel=0.25), f"closing {t_close:.2f} ms vs paper {PAPER_T_MS} ms"
    assert abs(t_open - t_close) <= 0.25 * PAPER_T_MS, f"opening {t_open:.2f} ms vs closing {t_close:.2f} ms"
    # Fig 7's current: it rises during the on-time towards 14 V / R and decays in the off-time
    assert 0.9 * 14.0 / m.params["coil_resistance_ohm"] < i.max() <= 14.0 / m.params["coil_resistance_ohm"]
    assert i[-1] >= 0.0


def test_current_dips_while_the_armature_moves() -> None:
    """The pull-in signature of Fig 7: the closing gap raises the inductance, so di/dt turns negative."""
    t, x, i, m = run_hsv(60.0, 0.02)
    on = t < 0.6 / m.params["pwm_frequency_hz"]
    moving = on & (x > 0.0) & (x < 1e3 * m.p[hsv.P_XMAX])
    assert moving.any()
    assert np.min(np.diff(i[moving])) < 0.0
    before = on & (x == 0.0)
    assert np.all(np.diff(i[before]) > 0.0)


def test_end_stops_hold() -> None:
    x_max_mm = 1e3 * hsv.pack(load_params(hsv.HSV.PARAMS_FILE))[hsv.P_XMAX]  # type: ignore[arg-type]
    for rest in (0.0, 0.6):
        m = hsv.HSV({"ball_restitution": rest})
        xs = []
        k = 0
        for duty in (100.0, 0.0, 35.0, 80.0, 60.0):
            m.inputs["duty_pct"] = duty
            for _ in range(4000):
                m.step(k * H, H)
                k += 1
                xs.append(m.outputs["ball_position_mm"])
            if duty == 100.0:
                assert m.outputs["ball_position_mm"] == x_max_mm and m.x[hsv.X_VS] == 0.0
            if duty == 0.0:
                assert m.outputs["ball_position_mm"] == 0.0 and m.x[hsv.X_VS] == 0.0
        assert min(xs) == 0.0 and max(xs) == x_max_mm
    # disabled driver: the spring holds the ball on its seat whatever the duty
    m = hsv.HSV()
    m.inputs.update(duty_pct=100.0, hsv_enable=0.0)
    for k in range(2000):
        m.step(k * H, H)
    assert m.outputs["ball_position_mm"] == 0.0 and m.outputs["coil_current_a"] == 0.0


def mean_hsv_flow(mode: str, duty: float, f: float, load_bar: float = 5.0) -> float:
    """Mean working-port flow [L/min] over the PWM periods after 0.2 s, at a fixed load pressure."""
    m = hsv.HSV({"mode": mode, "pwm_frequency_hz": f})
    m.inputs.update(duty_pct=duty, load_pressure_bar=load_bar)
    dt = 1e-4
    n0 = round(0.2 / dt)
    n1 = round(max(1, round(0.1 * f)) / f / dt)
    q = []
    for k in range(n0 + n1):
        m.step(k * dt, dt)
        if k >= n0:
            q.append(m.outputs["hsv_flow_lpm"])
    return float(np.mean(q))


def mean_cylinder_pressure(mode: str, duty: float, f: float) -> tuple[float, float]:
    """(mean, peak-to-peak) cylinder pressure [bar] over the PWM periods of 0.6-0.8 s, HSV + cylinder."""
    m = ClutchHydraulics({"hsv.mode": mode, "hsv.pwm_frequency_hz": f})
    m.inputs["duty_pct"] = duty
    dt = 1e-4
    n0, n1 = round(0.6 / dt), round(0.2 / dt)
    pc = []
    for k in range(n0 + n1):
        m.step(k * dt, dt)
        if k >= n0:
            pc.append(m.outputs["cylinder_pressure_bar"])
    return float(np.mean(pc)), float(np.ptp(pc))


DUTIES = (10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0)


def test_switched_and_averaged_agree_on_mean_cylinder_pressure() -> None:
    """At 50 Hz the duty-averaged eq (9) gives the switched valve's mean cylinder pressure within 1 bar
    (5 % of the 20 bar supply) at every duty 10-90 %, although the pressure ripples by up to ~10 bar."""
    print("duty  p_switched (ripple)  p_averaged  [bar]")
    for duty in DUTIES:
        ps, ripple = mean_cylinder_pressure("switched", duty, 50.0)
        pa, _ = mean_cylinder_pressure("averaged", duty, 50.0)
        print(f"{duty:4.0f}  {ps:6.2f} ({ripple:5.2f})      {pa:6.2f}")
        assert abs(ps - pa) <= 1.0, f"duty {duty} %: switched {ps:.2f} bar vs averaged {pa:.2f} bar"


def test_switched_and_averaged_mean_flow_at_a_fixed_load() -> None:
    """HSV alone against 5 bar. Margin: 10 % of the full-open flow (4.1 L/min) at duties 30-70 %.

    Outside that range they part, as they must: at 10 % the 2 ms on-time is shorter than the valve's
    opening time, so the switched valve never leaves its seat (its flow is the full recycle flow,
    eq (9) with tau = 0), and at 90 % the 2 ms off-time is shorter than the closing time.
    """
    q_full = 0.611 * 1.9e-6 * math.sqrt(2 * 15e5 / 850.0) * 60000.0
    for duty in DUTIES:
        qs, qa = mean_hsv_flow("switched", duty, 50.0), mean_hsv_flow("averaged", duty, 50.0)
        print(f"duty {duty:4.0f} %: mean flow switched {qs:6.3f}, averaged {qa:6.3f} L/min")
        if 30.0 <= duty <= 70.0:
            assert abs(qs - qa) <= 0.1 * q_full, f"duty {duty} %: {qs:.3f} vs {qa:.3f} L/min"
    closed = mean_hsv_flow("averaged", 0.0, 50.0)
    fully_open = mean_hsv_flow("averaged", 100.0, 50.0)
    assert mean_hsv_flow("switched", 10.0, 50.0) == pytest.approx(closed, rel=1e-6)
    assert mean_hsv_flow("switched", 90.0, 50.0) == pytest.approx(fully_open, rel=1e-3)


def test_where_switched_and_averaged_disagree() -> None:
    """The averaged form holds while the PWM period is long against the valve's opening/closing
    times (~4 ms) AND short against the cylinder's pressure time constant (~20 ms in contact).

    - 10 Hz: the valve follows every edge (mean flow at a fixed load within 2 %), but the cylinder
      fills and drains within each period: the pressure swings by > 15 bar and its mean is off by
      > 2 bar at 60 %, where the averaged form sees a steady pressure.
    - 100 Hz: the 3 ms on-time at 30 % is shorter than the opening time: the switched valve stays
      shut while eq (9) with tau = 0.3 feeds the cylinder to 3 bar.
    """
    qs, qa = mean_hsv_flow("switched", 60.0, 10.0), mean_hsv_flow("averaged", 60.0, 10.0)
    assert qs == pytest.approx(qa, rel=0.02)
    ps, ripple = mean_cylinder_pressure("switched", 60.0, 10.0)
    pa, _ = mean_cylinder_pressure("averaged", 60.0, 10.0)
    print(f"10 Hz, 60 %: p switched {ps:.2f} bar (ripple {ripple:.1f}), averaged {pa:.2f} bar")
    assert ripple > 15.0 and abs(ps - pa) > 2.0
    ps, _ = mean_cylinder_pressure("switched", 30.0, 100.0)
    pa, _ = mean_cylinder_pressure("averaged", 30.0, 100.0)
    print(f"100 Hz, 30 %: p switched {ps:.2f} bar, averaged {pa:.2f} bar")
    assert ps < 0.2 and pa > 2.5


def test_flow_gains_of_eq_11() -> None:
    """k1, k2 of eq (11) are the derivatives of the averaged eq (9) (numerically, away from dp = 0)."""
    prm = load_params(hsv.HSV.PARAMS_FILE)  # type: ignore[arg-type]
    p = hsv.pack(prm)
    p[hsv.P_MODE] = hsv.MODE_AVERAGED
    x = hsv.initial_state(p)
    ps, tau, pc = 20e5, 0.4, 6e5

    def q_net(tau_: float, pc_: float) -> float:
        x[hsv.X_AVG] = tau_
        q_in, q_out = hsv.port_flows(x, p, ps, pc_)
        return float(q_in - q_out)

    g = hsv.flow_gains(prm, tau, pc, ps)
    k1 = (q_net(tau + 1e-6, pc) - q_net(tau - 1e-6, pc)) / 2e-6
    k2 = -(q_net(tau, pc + 10.0) - q_net(tau, pc - 10.0)) / 20.0
    assert g.k1 == pytest.approx(k1, rel=2e-3)
    assert g.k2 == pytest.approx(k2, rel=2e-3)
    assert g.k2_printed < 0.5 * g.k2  # the printed k2 lacks the recycle-port term


def test_bad_parameters_are_one_line_errors() -> None:
    with pytest.raises(ConfigError, match=r'parameter "mode" must be "switched" or "averaged", but got "pulsed"') as e:
        hsv.HSV({"mode": "pulsed"})
    assert "\n" not in str(e.value) and "hsv.yaml" in str(e.value)
    with pytest.raises(ConfigError, match=r'"ball_travel_mm" less than or equal to max_air_gap_mm 0.25, but got 0.3'):
        hsv.HSV({"ball_travel_mm": 0.3})
    with pytest.raises(ConfigError, match=r'"pwm_frequency_hz" greater than or equal to 1.0, but got 0'):
        hsv.HSV({"pwm_frequency_hz": 0})
