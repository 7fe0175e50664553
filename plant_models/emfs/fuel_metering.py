"""Fuel metering system (FMS) of the AGT-1500 EMFS: the black-box transfer function of seed 003.

Seed 003, section IV.C, eq (35): command voltage [V] -> flow voltage [V]; flow [PPH] = 100 x V.
How the printed, unstable G(s) is realised is explained in ``fuel_metering.yaml`` and tested in
``tests/test_fuel_metering.py``.

Downstream of the metering valve, the cutoff solenoid shuts the flow to the engine off and the
backup-flow solenoid opens a fixed backup path (both on/off).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from plant_models.lti import Cancellation, FloatArray, c2d_zoh, minimal_realisation, tf2ss
from rig.errors import ConfigError
from rig.model import Model, Params, Port


def realised_tf(params: Params) -> tuple[FloatArray, FloatArray, list[Cancellation]]:
    """Numerator and denominator the plant runs, from the printed (35) and the realisation choice."""
    num = params.vector("num_printed")
    den = params.vector("den_printed")
    kind = params["realisation"]
    if kind == "printed":
        return np.asarray(num), np.asarray(den), []
    if kind == "minimal":
        return minimal_realisation(num, den, params.number("cancel_rel_tol", minimum=0.0, maximum=1.0))
    raise ConfigError(f'{params.origin}: parameter "realisation" must be "minimal" or "printed", but got "{kind}".')


def fms_dynamics(t: float, x: FloatArray, u: FloatArray, params: tuple[FloatArray, FloatArray]) -> FloatArray:
    """dx/dt of the realised (35) in controllable canonical form.

    t [s], x [state of the canonical form], u = [command voltage V]; params = (A, B).
    """
    A, B = params
    return A @ x + B @ u


class FuelMeteringSystem(Model):
    """Eq (35), discretised exactly (zero-order hold) at the step the loop gives."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "command_v": Port("V", 0.0, "FMS command voltage from the DECU"),
        "cutoff": Port("-", 0.0, "cutoff solenoid: 1 closes the line to the engine"),
        "backup": Port("-", 0.0, "backup-flow solenoid: 1 opens the fixed backup flow"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "flow_v": Port("V", 0.0, "flow voltage of the metering system (eq 35 output)"),
        "flow_pph": Port("PPH", 0.0, "fuel flow to the engine"),
        "valve_pct": Port("%", 0.0, "metering valve position"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("fuel_metering.yaml")

    def __init__(self, params: Params | dict[str, Any] | str | Path | None = None) -> None:
        resolved = self.resolve_params(params)
        num, den, self.cancellations = realised_tf(resolved)
        self.A, self.B, self.C, self.D = tf2ss(num, den)
        self._dt = 0.0
        self._Ad = np.eye(self.A.shape[0])
        self._Bd = np.zeros_like(self.B)
        self._pph_per_volt = resolved.number("pph_per_volt", minimum=0.0)
        self._full_flow = resolved.number("valve_full_flow_pph", minimum=1e-9)
        self._backup_flow = resolved.number("backup_flow_pph", minimum=0.0)
        super().__init__(resolved)

    def reset(self) -> None:
        self.x = np.zeros(self.A.shape[0])
        self._xs = [0.0] * self.A.shape[0]
        self._c = [float(c) for c in self.C[0]]
        self._d = float(self.D[0, 0])
        self._output(0.0)

    def _output(self, u: float) -> None:
        # floats, not numpy: at 1 kHz the 2-state products cost less than numpy's call overhead
        flow_v = sum(c * xi for c, xi in zip(self._c, self._xs, strict=True)) + self._d * u
        metered_pph = max(0.0, flow_v * self._pph_per_volt)  # a valve cannot flow backwards
        if self.inputs.get("backup", 0.0) >= 0.5:
            metered_pph = max(metered_pph, self._backup_flow)
        self.outputs["flow_v"] = max(0.0, flow_v)
        self.outputs["valve_pct"] = min(100.0, 100.0 * metered_pph / self._full_flow)
        self.outputs["flow_pph"] = 0.0 if self.inputs.get("cutoff", 0.0) >= 0.5 else metered_pph

    def step(self, t: float, dt: float) -> None:
        if dt != self._dt:
            self._Ad, Bd = c2d_zoh(self.A, self.B, dt)
            self._Bd = Bd[:, 0]
            self._dt = dt
            self._ad = self._Ad.tolist()
            self._bd = self._Bd.tolist()
        u = self.inputs["command_v"]
        x = self._xs
        if len(x) == 2:  # the minimal realisation: written out
            (a00, a01), (a10, a11) = self._ad
            b0, b1 = self._bd
            x = [a00 * x[0] + a01 * x[1] + b0 * u, a10 * x[0] + a11 * x[1] + b1 * u]
        else:
            x = [sum(a * xi for a, xi in zip(row, x, strict=True)) + b * u for row, b in zip(self._ad, self._bd, strict=True)]
        self._xs = x
        self.x[:] = x
        self._output(u)

    def states(self) -> dict[str, float]:
        return {f"x{i}": float(v) for i, v in enumerate(self.x)}
