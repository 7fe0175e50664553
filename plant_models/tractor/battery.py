"""Li-ion battery of the tractor: seed 004 section 3.2.3, a charge integrator with SOC limits.

The electrical power asked of the battery (``power_w``, positive discharging) is drawn through the
series resistance R from the open-circuit voltage V_oc (the nominal 200 V: the thesis prints no
voltage curve)::

    P = V_oc I - R I^2   ->   I = (V_oc - sqrt(V_oc^2 - 4 R P)) / (2 R)      (the root with I -> P/V_oc)
    V = V_oc - R I                                                          terminal voltage
    d SOC/dt = -I / (3600 C)                                                SOC as a fraction, C in A h

- more power than the pack can give (P > V_oc^2 / 4R, 500 kW) is cut to that maximum;
- SOC limits: at or below ``soc_min_pct`` no current flows out, at or above ``soc_max_pct`` none
  flows in (``limited`` = 1 while a demand is refused); the SOC is clamped to the limits after each
  substep (:func:`post_step`), so an integration step never carries it past one.

Units: ports in W, V, A, %; the state is the SOC as a fraction, packed parameters SI.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numba import njit

from plant_models.compiled import CompiledModel, Kernels, index_order
from plant_models.integrators import FloatArray, kernel, ode3_substeps
from rig.errors import ConfigError
from rig.model import Params, Port

# states
X_SOC = 0  # state of charge [fraction 0..1]
NX = 1

# inputs (port units)
U_POWER = 0  # electrical power asked of the battery [W], positive = discharging
NU = 1

# outputs (port units)
Y_SOC_PCT = 0  # [%]
Y_VOLTAGE = 1  # terminal voltage [V]
Y_CURRENT = 2  # [A], positive = discharging
Y_POWER = 3  # power delivered at the terminals [W], positive = discharging
Y_OCV = 4  # open-circuit voltage [V]
Y_LIMITED = 5  # 1 while the demand is refused or cut (SOC limit, maximum power) [0/1]
NY = 6

# packed parameters (SI)
P_VOC = 0  # open-circuit voltage [V]
P_R = 1  # series resistance [ohm]
P_INV_Q = 2  # 1 / (3600 C) [1/(A s)]
P_SOC0 = 3  # initial SOC [fraction]
P_SOC_MIN = 4  # [fraction]
P_SOC_MAX = 5  # [fraction]
P_H = 6  # substep [s]
NP = 7


def pack(params: Params) -> FloatArray:
    """The packed SI parameter vector ``p``; range and consistency checks with one-line errors."""
    o = params.origin
    voc = params.number("nominal_voltage_v", minimum=1.0)
    c = params.number("rated_capacity_ah", minimum=1e-3)
    r = params.number("series_resistance_ohm", minimum=1e-6)
    soc_min = params.number("soc_min_pct", minimum=0.0, maximum=100.0)
    soc_max = params.number("soc_max_pct", minimum=0.0, maximum=100.0)
    if not soc_max > soc_min:
        raise ConfigError(
            f'{o}: expected parameter "soc_max_pct" greater than soc_min_pct {soc_min}, but got {soc_max}.'
        )
    soc0 = params.number("initial_soc_pct", minimum=soc_min, maximum=soc_max)
    h = params.number("substep_s", minimum=1e-6, maximum=1.0)
    p = np.zeros(NP)
    p[P_VOC] = voc
    p[P_R] = r
    p[P_INV_Q] = 1.0 / (3600.0 * c)
    p[P_SOC0] = soc0 / 100.0
    p[P_SOC_MIN] = soc_min / 100.0
    p[P_SOC_MAX] = soc_max / 100.0
    p[P_H] = h
    return p


@njit(cache=True)
def initial_state(p: Any) -> Any:  # pragma: no cover - compiled
    """x0: the initial SOC (50 %)."""
    x = np.zeros(NX)
    x[X_SOC] = p[P_SOC0]
    return x


@kernel(inline="always")
def current_for_power(power: float, soc: float, p: Any) -> tuple[float, float]:  # pragma: no cover - compiled
    """(current [A], limited 0/1) for the power [W] asked at this SOC [fraction]."""
    if (power > 0.0 and soc <= p[P_SOC_MIN]) or (power < 0.0 and soc >= p[P_SOC_MAX]):
        return 0.0, 1.0  # the battery management refuses it
    voc, r = p[P_VOC], p[P_R]
    disc = voc * voc - 4.0 * r * power
    if disc <= 0.0:
        return float(voc / (2.0 * r)), 1.0  # the maximum power point V_oc^2 / 4R
    # I = (V - sqrt(V^2 - 4RP)) / 2R, written as 2P / (V + sqrt(...)) to keep its digits at small P
    return float(2.0 * power / (voc + math.sqrt(disc))), 0.0


@kernel
def rhs(t: float, x: Any, u: Any, p: Any, dx: Any) -> None:  # pragma: no cover - compiled
    """d SOC/dt = -I / (3600 C)."""
    i, _ = current_for_power(u[U_POWER], x[X_SOC], p)
    dx[X_SOC] = -i * p[P_INV_Q]


@kernel
def post_step(t: float, x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    """After each substep: the SOC kept within its limits."""
    x[X_SOC] = min(max(x[X_SOC], p[P_SOC_MIN]), p[P_SOC_MAX])


@kernel
def outputs(t: float, x: Any, u: Any, p: Any, y: Any) -> None:  # pragma: no cover - compiled
    """Outputs in place (see ``Y_*``)."""
    i, limited = current_for_power(u[U_POWER], x[X_SOC], p)
    v = p[P_VOC] - p[P_R] * i
    y[Y_SOC_PCT] = 100.0 * x[X_SOC]
    y[Y_VOLTAGE] = v
    y[Y_CURRENT] = i
    y[Y_POWER] = v * i
    y[Y_OCV] = p[P_VOC]
    y[Y_LIMITED] = limited


@kernel
def advance(
    t: float, x: Any, u: Any, p: Any, h: float, n: int, w: Any
) -> float:  # pragma: no cover - compiled
    """n x (ODE3 substep of h [s] + :func:`post_step`); returns the end time."""
    return ode3_substeps(rhs, post_step, t, x, u, p, h, n, w)


INPUT_INDEX = {"power_w": U_POWER}
OUTPUT_INDEX = {
    "soc_pct": Y_SOC_PCT,
    "voltage_v": Y_VOLTAGE,
    "current_a": Y_CURRENT,
    "power_w": Y_POWER,
    "open_circuit_voltage_v": Y_OCV,
    "limited": Y_LIMITED,
}


class Battery(CompiledModel):
    """The tractor's Li-ion pack (seed 004 sec. 3.2.3): SOC from the current of the power asked."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "power_w": Port("W", 0.0, "electrical power asked of the battery, positive = discharging"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "soc_pct": Port("%", 50.0, "state of charge"),
        "voltage_v": Port("V", 200.0, "terminal voltage V_oc - R I"),
        "current_a": Port("A", 0.0, "current, positive = discharging"),
        "power_w": Port("W", 0.0, "power delivered at the terminals, positive = discharging"),
        "open_circuit_voltage_v": Port("V", 200.0, "open-circuit voltage (the nominal voltage)"),
        "limited": Port("0/1", 0.0, "1 while the demand is refused (SOC limit) or cut (maximum power)"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("battery.yaml")

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    INPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(INPUT_INDEX)
    OUTPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(OUTPUT_INDEX)
    STATE_NAMES: ClassVar[tuple[str, ...]] = ("soc",)

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_H])
