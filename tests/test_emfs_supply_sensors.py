"""EMFS supply (9 bar regulator, pump up to 4500 r/min) and the rig's sensors (seed 003 III, V.C)."""

from __future__ import annotations

import numpy as np
import pytest

from plant_models.emfs.sensors import PULSES_PER_REV, Sensors, min_sampling_hz
from plant_models.emfs.supply import Supply


def run_supply(m: Supply, seconds: float) -> None:
    for k in range(round(seconds * 1000)):
        m.step(k * 1e-3, 1e-3)


def test_regulator_holds_9_bar() -> None:
    """Seed 003 III: supply regulated at 9 bar. Margin: within the regulator band (0.3 bar) from
    no load to 80 % of the pump's delivery at 3000 r/min."""
    m = Supply()
    m.inputs["speed_setpoint_rpm"] = 3000.0
    run_supply(m, 3.0)
    assert m.outputs["supply_pressure_bar"] == pytest.approx(9.0, abs=0.05), "paper: 9 bar"
    q = m.outputs["pump_flow_lpm"]
    m.inputs["load_flow_lpm"] = 0.8 * q
    run_supply(m, 1.0)
    assert 8.7 <= m.outputs["supply_pressure_bar"] <= 9.0
    m.inputs["load_flow_lpm"] = 1.2 * q  # more than the pump gives: the pressure collapses
    run_supply(m, 1.0)
    assert m.outputs["supply_pressure_bar"] < 1.0


def test_pump_speed_limit_and_ramp() -> None:
    m = Supply()
    m.inputs["speed_setpoint_rpm"] = 9000.0
    run_supply(m, 0.5)
    assert m.outputs["pump_speed_rpm"] == pytest.approx(1500.0, rel=0.02)  # 3000 r/min/s ramp
    run_supply(m, 5.0)
    assert m.outputs["pump_speed_rpm"] == pytest.approx(4500.0, rel=1e-3)  # seed 003 V.C maximum


def test_daq_sampling_rate_from_the_pickup() -> None:
    """Seed 003 V.C: 29 pulses/rev at up to 4500 r/min needs >= 2.1 kHz (2175 Hz exactly)."""
    assert PULSES_PER_REV == 29
    assert min_sampling_hz(PULSES_PER_REV, 4500.0) == pytest.approx(2175.0)
    assert min_sampling_hz(PULSES_PER_REV, 4500.0) >= 2100.0


def test_pickup_counts_pulses_and_lvdt_quantises() -> None:
    s = Sensors()
    s.inputs.update(pump_speed_rpm=3000.0, igv_position_mm=12.3456, supply_pressure_bar=9.0)
    speeds = []
    for k in range(2000):
        s.step(k * 1e-3, 1e-3)
        speeds.append(s.outputs["pump_speed_rpm"])
    step = 60.0 / (29 * 0.1)
    assert np.mean(speeds[-1000:]) == pytest.approx(3000.0, abs=step)
    assert all(abs(v / step - round(v / step)) < 1e-6 for v in speeds[-1000:])  # whole counts
    assert abs(s.outputs["igv_position_mm"] - 12.3456) < 0.06
    assert abs(s.outputs["igv_position_mm"] / 0.005 - round(s.outputs["igv_position_mm"] / 0.005)) < 1e-6


def test_sensor_noise_repeats_with_its_seed() -> None:
    a, b = Sensors(), Sensors()
    out = []
    for m in (a, b):
        m.inputs["supply_pressure_bar"] = 9.0
        vals = []
        for k in range(100):
            m.step(k * 1e-3, 1e-3)
            vals.append(m.outputs["supply_pressure_bar"])
        out.append(vals)
    assert out[0] == out[1] and len(set(out[0])) > 1


def test_exact_step_matches_a_fine_ode3_of_the_same_equations() -> None:
    """supply.advance (exact per regime, 0.1 ms) against ODE3 of supply.rhs at 2 us."""
    from plant_models.emfs import supply
    from plant_models.integrators import ode3_advance, workspace

    m = Supply()
    u = np.array([2500.0, 3.0])
    xa, xb = supply.initial_state(m.p), supply.initial_state(m.p)
    xa[supply.X_SPEED] = xb[supply.X_SPEED] = 2000.0
    for k in range(500):  # 0.5 s: pressure build-up, regulator opening, speed ramp
        supply.advance(k * 1e-3, xa, u, m.p, 1e-4, 10, workspace(2))
        for j in range(500):
            ode3_advance(supply.rhs, k * 1e-3 + j * 2e-6, xb, u, m.p, 2e-6, 1, workspace(2))
            supply.post_step(0.0, xb, u, m.p)
    assert xa[supply.X_SPEED] == pytest.approx(xb[supply.X_SPEED], rel=1e-3)
    assert xa[supply.X_P] == pytest.approx(xb[supply.X_P], rel=2e-3)
