"""Torque converter with lock-up clutch of the tractor: seed 004 section 3.4, eqs (3.2)-(3.4).

Two steady-state curves of the speed ratio ``sr = w_turb / w_eng`` (no fluid dynamics, no state)::

    T_imp  = T_p(sr) (w_eng / w_r)^2                   (3.2) impeller (pump) torque, the engine's load
    T_turb = N_r(sr) T_imp                             (3.3) turbine torque
    T_p(sr) = 1000 - 4000 (sr - 0.5)^2  [Nm]            (3.3) primary torque at the rated speed w_r
    N_r(sr) = 2.5 (1 - sr)                             (3.4) torque ratio

with w_r = 2400 r/min (the coefficients are parameters). Outside the printed range:

- overrun (turbine faster than impeller, e.g. engine braking): the fluid works the other way, the
  turbine pumping and the impeller turbining, as a coupling (torque ratio 1):
  ``T_imp = T_turb = -T_p(w_eng / w_turb) (w_turb / w_r)^2`` (continuous with (3.2) at sr = 1,
  where T_p = 0);
- turbine turning backwards: sr clipped to 0 (stall); engine at rest or backwards: no torque.

Lock-up clutch (``lockup`` >= 0.5): the shafts turn together and the torque passes 1:1 ("the input
to output torque ratio of this clutch is 1:1"): ``T_imp = T_turb = lockup_torque_nm``, the torque
the engine side puts through the clutch (the driveline, which holds the shaft speeds, gives it);
speed ratio and torque ratio are then 1. The clutch is ideal (no capacity limit, no slip).

Units: ports in Nm, r/min; packed parameters SI (N m, rad/s).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numba import njit

from plant_models.compiled import CompiledModel, Kernels, index_order
from plant_models.integrators import FloatArray, kernel
from rig.errors import ConfigError
from rig.model import Params, Port

RPM = math.pi / 30.0  # rad/s per r/min

NX = 0  # no state: the converter is two steady-state curves

# inputs (port units)
U_ENGINE_SPEED = 0  # impeller (engine) speed w_eng [r/min]
U_TURBINE_SPEED = 1  # turbine speed w_turb [r/min]
U_LOCKUP = 2  # lock-up clutch engaged [0/1]
U_LOCKUP_TORQUE = 3  # torque through the locked clutch from the engine side [Nm]
NU = 4

# outputs (port units)
Y_IMPELLER_TORQUE = 0  # T_imp, the load on the engine [Nm]
Y_TURBINE_TORQUE = 1  # T_turb, to the transmission [Nm]
Y_SPEED_RATIO = 2  # w_turb / w_eng (1 when locked, 0 with the engine at rest) [-]
Y_TORQUE_RATIO = 3  # T_turb / T_imp as applied [-]
Y_PRIMARY_TORQUE = 4  # T_p at this speed ratio [Nm]
Y_LOCKED = 5  # [0/1]
NY = 6

# packed parameters (SI)
P_INV_WR2 = 0  # 1 / w_r^2 [1/(rad/s)^2]
P_TP_PEAK = 1  # [N m]
P_TP_CURV = 2  # [N m]
P_SR_PEAK = 3  # [-]
P_NR_STALL = 4  # [-]
P_H = 5  # substep [s]
NP = 6


def primary_torque_at(params: Params, sr: float) -> float:
    """T_p [Nm] of eq (3.3) at speed ratio sr, from the parameters (for checks and reports)."""
    d = sr - params.number("primary_torque_peak_ratio")
    return params.number("primary_torque_peak_nm") - params.number("primary_torque_curvature_nm") * d * d


def pack(params: Params) -> FloatArray:
    """The packed SI parameter vector ``p``; range checks with one-line errors."""
    o = params.origin
    wr = params.number("rated_speed_rpm", minimum=1.0) * RPM
    tp_peak = params.number("primary_torque_peak_nm", minimum=0.0)
    tp_curv = params.number("primary_torque_curvature_nm", minimum=0.0)
    sr_peak = params.number("primary_torque_peak_ratio", minimum=0.0, maximum=1.0)
    nr_stall = params.number("stall_torque_ratio", minimum=0.0)
    h = params.number("substep_s", minimum=1e-6, maximum=1.0)
    for sr in (0.0, 1.0):  # T_p is concave: >= 0 at both ends means >= 0 on [0, 1]
        tp = primary_torque_at(params, sr)
        if tp < 0.0:
            raise ConfigError(
                f"{o}: expected the primary torque T_p of eq 3.3 greater than or equal to 0 "
                f"at speed ratio {sr:g}, but got {tp:g} Nm."
            )
    p = np.zeros(NP)
    p[P_INV_WR2] = 1.0 / (wr * wr)
    p[P_TP_PEAK] = tp_peak
    p[P_TP_CURV] = tp_curv
    p[P_SR_PEAK] = sr_peak
    p[P_NR_STALL] = nr_stall
    p[P_H] = h
    return p


@njit(cache=True)
def initial_state(p: Any) -> Any:  # pragma: no cover - compiled
    """x0: empty (no state)."""
    return np.zeros(NX)


@kernel(inline="always")
def primary_torque(sr: float, p: Any) -> float:  # pragma: no cover - compiled
    """T_p(sr) [N m], eq (3.3) empirical."""
    d = sr - p[P_SR_PEAK]
    return float(p[P_TP_PEAK] - p[P_TP_CURV] * d * d)  # (3.3)


@kernel(inline="always")
def torque_ratio(sr: float, p: Any) -> float:  # pragma: no cover - compiled
    """N_r(sr) [-], eq (3.4)."""
    return float(p[P_NR_STALL] * (1.0 - sr))  # (3.4)


@kernel(inline="always")
def fluid_torques(
    w_eng: float, w_turb: float, p: Any
) -> tuple[float, float, float, float, float]:  # pragma: no cover - compiled
    """Open converter at w_eng, w_turb [rad/s]: (T_imp, T_turb [N m], speed ratio, torque ratio,
    T_p [N m])."""
    if w_eng <= 0.0:
        if w_turb <= 0.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0  # nothing turns the fluid forwards
        tp = primary_torque(0.0, p)  # turbine pumping into an impeller at rest
        t = -tp * w_turb * w_turb * p[P_INV_WR2]
        return t, t, 0.0, 1.0, tp
    if w_turb > w_eng:  # overrun: reverse coupling, torque ratio 1
        tp = primary_torque(w_eng / w_turb, p)
        t = -tp * w_turb * w_turb * p[P_INV_WR2]
        return t, t, w_turb / w_eng, 1.0, tp
    sr = max(w_turb, 0.0) / w_eng
    tp = primary_torque(sr, p)
    t_imp = tp * w_eng * w_eng * p[P_INV_WR2]  # (3.2)
    nr = torque_ratio(sr, p)
    return t_imp, nr * t_imp, sr, nr, tp  # (3.3)


@kernel
def post_step(t: float, x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    """No state, nothing to do."""


@kernel
def outputs(t: float, x: Any, u: Any, p: Any, y: Any) -> None:  # pragma: no cover - compiled
    """Outputs in place (see ``Y_*``)."""
    if u[U_LOCKUP] >= 0.5:
        tl = u[U_LOCKUP_TORQUE]  # lock-up clutch: 1:1
        y[Y_IMPELLER_TORQUE] = tl
        y[Y_TURBINE_TORQUE] = tl
        y[Y_SPEED_RATIO] = 1.0
        y[Y_TORQUE_RATIO] = 1.0
        y[Y_PRIMARY_TORQUE] = primary_torque(1.0, p)
        y[Y_LOCKED] = 1.0
        return
    t_imp, t_turb, sr, nr, tp = fluid_torques(u[U_ENGINE_SPEED] * RPM, u[U_TURBINE_SPEED] * RPM, p)
    y[Y_IMPELLER_TORQUE] = t_imp
    y[Y_TURBINE_TORQUE] = t_turb
    y[Y_SPEED_RATIO] = sr
    y[Y_TORQUE_RATIO] = nr
    y[Y_PRIMARY_TORQUE] = tp
    y[Y_LOCKED] = 0.0


@kernel
def advance(
    t: float, x: Any, u: Any, p: Any, h: float, n: int, w: Any
) -> float:  # pragma: no cover - compiled
    """No state to integrate; returns the end time t + n h [s]."""
    return t + n * h


INPUT_INDEX = {
    "engine_speed_rpm": U_ENGINE_SPEED,
    "turbine_speed_rpm": U_TURBINE_SPEED,
    "lockup": U_LOCKUP,
    "lockup_torque_nm": U_LOCKUP_TORQUE,
}
OUTPUT_INDEX = {
    "impeller_torque_nm": Y_IMPELLER_TORQUE,
    "turbine_torque_nm": Y_TURBINE_TORQUE,
    "speed_ratio": Y_SPEED_RATIO,
    "torque_ratio": Y_TORQUE_RATIO,
    "primary_torque_nm": Y_PRIMARY_TORQUE,
    "locked": Y_LOCKED,
}


class TorqueConverter(CompiledModel):
    """The tractor's torque converter (seed 004 eqs 3.2-3.4) with its 1:1 lock-up clutch."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "engine_speed_rpm": Port("r/min", 0.0, "impeller (engine) speed w_eng"),
        "turbine_speed_rpm": Port("r/min", 0.0, "turbine speed w_turb (transmission input)"),
        "lockup": Port("0/1", 0.0, "lock-up clutch engaged: the torque passes 1:1"),
        "lockup_torque_nm": Port("Nm", 0.0, "torque the engine side puts through the locked clutch"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "impeller_torque_nm": Port("Nm", 0.0, "T_imp, the converter's load on the engine (eq 3.2)"),
        "turbine_torque_nm": Port("Nm", 0.0, "T_turb, to the transmission (eq 3.3)"),
        "speed_ratio": Port("-", 0.0, "w_turb / w_eng (1 when locked)"),
        "torque_ratio": Port("-", 0.0, "N_r applied (eq 3.4; 1 when locked or overrunning)"),
        "primary_torque_nm": Port("Nm", 0.0, "T_p at this speed ratio (eq 3.3)"),
        "locked": Port("0/1", 0.0, "lock-up clutch engaged"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("torque_converter.yaml")

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    INPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(INPUT_INDEX)
    OUTPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(OUTPUT_INDEX)
    STATE_NAMES: ClassVar[tuple[str, ...]] = ()

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_H])
