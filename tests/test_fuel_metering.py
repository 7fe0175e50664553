"""Fuel metering system of seed 003 (eq 35) and the DECU fuel-flow loop, without the bus.

Published figure: G(s) = (5.245 s^3 + 106.1 s^2 - 4.232 s + 10.4) / (s^4 + 10.6 s^3 + 54.1 s^2 - 1.147 s + 4.644),
flow voltage x 100 = PPH. The plant runs its minimal (stable) realisation; these tests hold that
realisation against the printed G(s)'s own step response, computed here independently by residues.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers.decu.fuel_flow import FAULT_FUEL_FLOW_FEEDBACK_LOST, FuelFlowController
from plant_models.emfs.fuel_metering import FuelMeteringSystem

NUM = [5.245, 106.1, -4.232, 10.4]
DEN = [1.0, 10.6, 54.1, -1.147, 4.644]


def printed_step(t: np.ndarray) -> np.ndarray:
    """Unit step response of the printed eq 35 by partial fractions of G(s)/s (no state space)."""
    poles = np.roots(DEN)
    dden = np.polyder(DEN)
    y = np.full(t.shape, np.polyval(NUM, 0) / np.polyval(DEN, 0), dtype=complex)
    for p in poles:
        r = np.polyval(NUM, p) / (p * np.polyval(dden, p))
        y += r * np.exp(p * t)
    return y.real


def run_plant(model: FuelMeteringSystem, u: float, t_end: float, dt: float = 1e-3) -> np.ndarray:
    out = []
    model.inputs["command_v"] = u
    for k in range(round(t_end / dt)):
        model.step(k * dt, dt)
        out.append(model.outputs["flow_v"])
    return np.array(out)


def test_printed_denominator_is_unstable_and_nearly_cancelled() -> None:
    poles = np.roots(DEN)
    zeros = np.roots(NUM)
    rhp = poles[poles.real > 0]
    assert len(rhp) == 2
    assert rhp[0].real == pytest.approx(0.0189, abs=2e-4)
    assert abs(rhp[0].imag) == pytest.approx(0.2915, abs=2e-4)
    near = min(abs(zeros - rhp[0]))
    assert near < 0.1 * abs(rhp[0])  # the pair the realisation removes


def test_minimal_realisation_is_stable_second_order() -> None:
    m = FuelMeteringSystem()
    assert len(m.cancellations) == 2
    assert m.A.shape == (2, 2)
    assert np.all(np.linalg.eigvals(m.A).real < 0)


@pytest.mark.parametrize(("t_max", "margin"), [(2.0, 0.01), (3.0, 0.035)])
def test_step_matches_printed_transfer_function(t_max: float, margin: float) -> None:
    """Over the first seconds the plant follows the printed step response.

    Margin: 1 % of the final value over 0-2 s, 3.5 % over 0-3 s; after that the printed G(s)
    drifts on its unstable 0.29 rad/s mode and is no longer a reference.
    """
    dt = 1e-3
    u = 2.0
    y = run_plant(FuelMeteringSystem(), u, t_max, dt)
    t = dt * np.arange(1, len(y) + 1)
    ref = u * printed_step(t)
    final = u * 1.954
    err = np.max(np.abs(y - ref)) / final
    print(f"max |model - printed| over 0-{t_max} s: {100 * err:.2f} % of final (margin {100 * margin:.1f} %)")
    assert err <= margin
    # the shape the paper's figure shows: ~4 % overshoot near 0.5 s, settled by 1 s
    assert np.max(y) == pytest.approx(max(ref), rel=0.01)


def test_printed_realisation_diverges() -> None:
    """Running eq 35 as printed is not an option: its slow mode grows without bound."""
    m = FuelMeteringSystem({"realisation": "printed"})
    y = run_plant(m, 1.0, 200.0, dt=1e-2)
    assert np.max(np.abs(y[-2000:] - 2.24)) > 5.0


def test_flow_scale_cutoff_and_backup() -> None:
    m = FuelMeteringSystem()
    run_plant(m, 3.0, 5.0)
    assert m.outputs["flow_pph"] == pytest.approx(100.0 * m.outputs["flow_v"], rel=1e-9)
    assert m.outputs["flow_pph"] == pytest.approx(300.0 * 1.954, rel=1e-3)
    m.inputs["cutoff"] = 1.0
    m.step(5.0, 1e-3)
    assert m.outputs["flow_pph"] == 0.0
    m.inputs["cutoff"] = 0.0
    m.inputs["backup"] = 1.0
    run_plant(m, 0.0, 10.0)
    assert m.outputs["flow_pph"] == pytest.approx(180.0)


def closed_loop(pla: float, t_end: float, flow_valid: float = 1.0) -> tuple[FuelMeteringSystem, FuelFlowController]:
    plant, ctl = FuelMeteringSystem(), FuelFlowController()
    ctl.inputs.update(run_request=1.0, pla_deg=pla, flow_valid=flow_valid)
    dt_c, dt_p = 0.01, 0.001
    for k in range(round(t_end / dt_c)):
        ctl.inputs["flow_pph"] = plant.outputs["flow_pph"]
        ctl.step(k * dt_c, dt_c)
        plant.inputs["command_v"] = ctl.outputs["command_v"]
        plant.inputs["cutoff"] = ctl.outputs["cutoff"]
        for j in range(10):
            plant.step(k * dt_c + j * dt_p, dt_p)
    return plant, ctl


def test_decu_tracks_schedule() -> None:
    plant, ctl = closed_loop(pla=60.0, t_end=8.0)
    assert ctl.outputs["demand_pph"] == pytest.approx(560.0)
    assert plant.outputs["flow_pph"] == pytest.approx(560.0, abs=1.0)
    assert ctl.outputs["fault"] == 0


def test_decu_feedback_loss_runs_open_loop_with_fault() -> None:
    plant, ctl = closed_loop(pla=60.0, t_end=8.0, flow_valid=0.0)
    assert ctl.outputs["fault"] == FAULT_FUEL_FLOW_FEEDBACK_LOST
    assert ctl.integral_v == 0.0
    # feed-forward alone through the calibrated DC gain
    assert plant.outputs["flow_pph"] == pytest.approx(560.0, rel=0.01)


def test_decu_anti_windup() -> None:
    """A demand the command range cannot reach saturates without winding the integrator up."""
    ctl = FuelFlowController({"command_max_v": 6.0, "demand_rate_pph_per_s": 1e6})
    ctl.inputs.update(run_request=1.0, pla_deg=120.0, flow_pph=0.0)
    for k in range(500):
        ctl.step(k * 0.01, 0.01)
    held = ctl.integral_v
    for k in range(500, 1000):
        ctl.step(k * 0.01, 0.01)
    assert ctl.outputs["command_v"] == 6.0
    assert ctl.integral_v == held  # no integration while pushed against the limit
    ctl.inputs["flow_pph"] = 1000.0  # flow reaches the demand: the command leaves the limit at once
    ctl.step(10.0, 0.01)
    assert ctl.outputs["command_v"] < 6.0
