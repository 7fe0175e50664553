"""EMFS supply (seed 003 sections III and V): motor-driven main pump and the 9 bar regulator.

Test rig (V.A): an AC inverter sets the speed of the motor that drives the main hydraulic pump
through a belt; the pump feeds the IGV and PTS servo valves and the metering valve; a pressure
regulator valve holds the supply at 9 bar (III). Model:

- drive: the inverter's speed ramp and the motor's mechanical lag as a first-order response of the
  pump speed n to the speed set-point, rate-limited:  dn/dt = clamp((n_set - n) / tau_m, +-a_max);
- pump: positive displacement with volumetric efficiency, Q_p = D n eta_v;
- supply line: dP/dt = beta / V (Q_p - Q_reg(P) - Q_load - c_leak P), solved exactly per step
  within each regime (see :func:`advance`; :func:`rhs` is the same equation, for analysis);
- regulator: a relief-type regulator that opens past its cracking pressure with the gain that
  holds 9 bar at the rated flow, Q_reg = K_reg max(0, P - P_crack).
The load flow Q_load (the servos' and the metering valve's consumption) is an input.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from plant_models.compiled import CompiledModel, Kernels
from plant_models.integrators import FloatArray, kernel
from rig.model import Params, Port

PA_PER_BAR = 1.0e5
M3S_PER_LPM = 1.0e-3 / 60.0
RAD_PER_RPM = math.pi / 30.0

X_SPEED, X_P = 0, 1  # pump speed [r/min], supply pressure [Pa]
NX = 2
U_SPEED_SET, U_LOAD_FLOW = 0, 1  # speed set-point [r/min], consumers' flow [L/min]
NU = 2
Y_SPEED_RPM, Y_PRESSURE_BAR, Y_PUMP_FLOW_LPM, Y_REGULATOR_FLOW_LPM = 0, 1, 2, 3
NY = 4
(P_TAU, P_AMAX, P_NMAX, P_DISP, P_ETAV, P_BETA_V, P_CRACK, P_KREG, P_LEAK, P_H, P_N0, P_P0) = range(12)
NP = 12


def pack(params: Params) -> FloatArray:
    """Packed SI parameters from supply.yaml."""
    n = params.number
    p = np.zeros(NP)
    p[P_TAU] = n("drive_time_constant_s", minimum=1e-3)
    p[P_AMAX] = n("drive_max_acceleration_rpm_per_s", minimum=1.0)
    p[P_NMAX] = n("pump_max_speed_rpm", minimum=1.0)
    p[P_DISP] = n("pump_displacement_cm3_per_rev", minimum=0.0) * 1e-6 / 60.0  # m^3 per (r/min * s)
    p[P_ETAV] = n("pump_volumetric_efficiency", minimum=0.0, maximum=1.0)
    p[P_BETA_V] = n("bulk_modulus_mpa", minimum=1.0) * 1e6 / (n("line_volume_cm3", minimum=1e-3) * 1e-6)
    p_reg = n("regulated_pressure_bar", minimum=0.1) * PA_PER_BAR
    band = n("regulator_band_bar", minimum=1e-3) * PA_PER_BAR
    rated = n("regulator_rated_flow_lpm", minimum=1e-6) * M3S_PER_LPM
    p[P_CRACK] = p_reg - band  # opens at p_reg - band, passes the rated flow at p_reg
    p[P_KREG] = rated / band
    p[P_LEAK] = n("leakage_lpm_per_bar", minimum=0.0) * M3S_PER_LPM / PA_PER_BAR
    p[P_H] = n("substep_s", minimum=1e-7, maximum=1e-3)
    p[P_N0] = n("initial_speed_rpm", minimum=0.0)
    p[P_P0] = n("initial_pressure_bar", minimum=0.0) * PA_PER_BAR
    return p


@kernel
def rhs(t: float, x: Any, u: Any, p: Any, dx: Any) -> None:  # pragma: no cover - compiled
    n_set = min(max(u[U_SPEED_SET], 0.0), p[P_NMAX])
    a = (n_set - x[X_SPEED]) / p[P_TAU]
    dx[X_SPEED] = min(max(a, -p[P_AMAX]), p[P_AMAX])
    q_p = p[P_DISP] * max(x[X_SPEED], 0.0) * p[P_ETAV]
    q_reg = p[P_KREG] * max(0.0, x[X_P] - p[P_CRACK])
    dx[X_P] = p[P_BETA_V] * (q_p - q_reg - u[U_LOAD_FLOW] * M3S_PER_LPM - p[P_LEAK] * x[X_P])


@kernel
def post_step(t: float, x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    if x[X_P] < 0.0:
        x[X_P] = 0.0  # the line cannot go below vapour pressure (gauge 0, cavitation neglected)
    if x[X_SPEED] < 0.0:
        x[X_SPEED] = 0.0


@kernel
def outputs(t: float, x: Any, u: Any, p: Any, y: Any) -> None:  # pragma: no cover - compiled
    y[Y_SPEED_RPM] = x[X_SPEED]
    y[Y_PRESSURE_BAR] = x[X_P] / PA_PER_BAR
    y[Y_PUMP_FLOW_LPM] = p[P_DISP] * max(x[X_SPEED], 0.0) * p[P_ETAV] / M3S_PER_LPM
    y[Y_REGULATOR_FLOW_LPM] = p[P_KREG] * max(0.0, x[X_P] - p[P_CRACK]) / M3S_PER_LPM


@kernel
def advance(t: float, x: Any, u: Any, p: Any, h: float, n: int, w: Any) -> float:  # pragma: no cover - compiled
    """n steps of h, each solved exactly: both equations are linear within a regime (drive on its
    ramp or on its lag; regulator shut or open), so each step is an exponential decay towards the
    regime's equilibrium, stable for any h (the ODE3 of :func:`rhs` would need h < 5e-5 s for the
    stiff line: beta/V K_reg = 4.8e4 1/s). The regime is taken at the start of each step."""
    n_set = min(max(u[U_SPEED_SET], 0.0), p[P_NMAX])
    q_load = u[U_LOAD_FLOW] * M3S_PER_LPM
    decay_n = math.exp(-h / p[P_TAU])
    for _ in range(n):
        # drive: first-order lag towards the set-point, rate-limited by the inverter's ramp
        gap = n_set - x[X_SPEED]
        if abs(gap) / p[P_TAU] > p[P_AMAX]:
            step = p[P_AMAX] * h
            x[X_SPEED] += step if gap > 0.0 else -step
        else:
            x[X_SPEED] = n_set - gap * decay_n
        # line: dP/dt = a (b - P) with the regulator open (P > P_crack) or shut
        q_p = p[P_DISP] * max(x[X_SPEED], 0.0) * p[P_ETAV]
        if x[X_P] > p[P_CRACK]:
            g = p[P_KREG] + p[P_LEAK]
            b = (q_p - q_load + p[P_KREG] * p[P_CRACK]) / g
        else:
            g = p[P_LEAK]
            b = (q_p - q_load) / g if g > 0.0 else 1e30
        a = p[P_BETA_V] * g
        if a > 0.0:
            x[X_P] = b + (x[X_P] - b) * math.exp(-a * h)
        else:
            x[X_P] += p[P_BETA_V] * (q_p - q_load) * h
        post_step(t, x, u, p)
        t += h
    return t


def initial_state(p: FloatArray) -> FloatArray:
    x = np.zeros(NX)
    x[X_SPEED] = p[P_N0]
    x[X_P] = p[P_P0]
    return x


class Supply(CompiledModel):
    """Pump drive, pump and 9 bar regulator; see the module docstring."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "speed_setpoint_rpm": Port("r/min", 0.0, "pump drive inverter set-point (0..4500)"),
        "load_flow_lpm": Port("L/min", 0.0, "flow drawn by the servo valves and the metering valve"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "pump_speed_rpm": Port("r/min", 0.0, "main pump speed"),
        "supply_pressure_bar": Port("bar", 0.0, "regulated supply pressure"),
        "pump_flow_lpm": Port("L/min", 0.0, "pump delivery"),
        "regulator_flow_lpm": Port("L/min", 0.0, "flow spilled by the regulator"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("supply.yaml")
    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    INPUT_ORDER = ("speed_setpoint_rpm", "load_flow_lpm")
    OUTPUT_ORDER = ("pump_speed_rpm", "supply_pressure_bar", "pump_flow_lpm", "regulator_flow_lpm")
    STATE_NAMES = ("pump_speed_rpm", "supply_pressure_pa")

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_H])
