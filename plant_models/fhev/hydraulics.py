"""Main-clutch hydraulics of the FHEV: the HSV (eqs 7-9) and the clutch cylinder (eq 10) in one kernel.

Seed 000 section 4, Fig 5: supply (pump 1, relief valve 2, accumulator 5: the supply pressure is an
input) -> HSV 9 (two-position three-port, PWM) -> working line -> cylinder 7; the reversing valve 10,
energised, releases the cylinder to the tank (powered off during engagement, section 4).

The HSV flow depends on the cylinder pressure and the cylinder pressure on that flow, so the two are
integrated together at one substep: the state vector is the HSV's states followed by the
cylinder's, the parameter vector the HSV's packed parameters followed by the cylinder's. The kernel
calls the components' own numba functions (:func:`plant_models.fhev.hsv.derivs`,
:func:`~plant_models.fhev.hsv.port_flows`, :func:`plant_models.fhev.clutch_actuator.derivs` ...),
so what their tests validate is what runs here.

Parameters: the two YAML files merged, names prefixed ``hsv.`` and ``cylinder.`` (so a rig config
overrides e.g. ``hsv.mode: averaged``). The coupled substep is the smaller of the two components'
``substep_s`` (the cylinder's alone in averaged mode). ``cylinder.input_mode`` is a stand-alone option and is ignored here (the flow is the
HSV's).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from plant_models.compiled import CompiledModel, Kernels
from plant_models.fhev import clutch_actuator as cyl
from plant_models.fhev import hsv
from plant_models.fhev.clutch_actuator import OperatingPoint, contact_force
from plant_models.fhev.clutch_actuator import derivs as cyl_derivs
from plant_models.fhev.clutch_actuator import post as cyl_post
from plant_models.fhev.clutch_actuator import release_flow as cyl_release_flow
from plant_models.fhev.hsv import M3S_PER_LPM, PA_PER_BAR
from plant_models.fhev.hsv import ball_position as hsv_ball_position
from plant_models.fhev.hsv import current_output as hsv_current
from plant_models.fhev.hsv import derivs as hsv_derivs
from plant_models.fhev.hsv import port_flows as hsv_port_flows
from plant_models.fhev.hsv import post as hsv_post
from plant_models.integrators import FloatArray, kernel, ode3_substeps
from rig.errors import ConfigError
from rig.model import Params, Port, load_params

HSV_YAML = Path(hsv.__file__).with_name("hsv.yaml")
CYLINDER_YAML = Path(cyl.__file__).with_name("clutch_actuator.yaml")

# states: the HSV's, then the cylinder's
X_CYL = hsv.NX  # offset of the cylinder states
X_PHI = hsv.X_PHI  # HSV flux [Wb]
X_XS = hsv.X_XS  # ball displacement [m]
X_VS = hsv.X_VS  # ball velocity [m/s]
X_AVG = hsv.X_AVG  # averaged-mode opening [-]
X_DUTY = hsv.X_DUTY  # latched PWM duty [0..1]
X_PWM_K = hsv.X_PWM_K  # PWM period index [-]
X_PC = X_CYL + cyl.X_PC  # cylinder pressure [Pa]
X_XP = X_CYL + cyl.X_XP  # piston displacement [m]
X_VP = X_CYL + cyl.X_VP  # piston velocity [m/s]
NX = hsv.NX + cyl.NX

# inputs (port units)
U_DUTY_PCT = 0  # HSV PWM duty [%]
U_HSV_ENABLE = 1  # HSV driver enable [0/1]
U_REVERSING_VALVE = 2  # 1 releases the cylinder to the tank [0/1]
U_SUPPLY_VOLTAGE_V = 3  # HSV driver supply [V]
U_SUPPLY_PRESSURE_BAR = 4  # line pressure at the HSV supply port [bar]
NU = 5

# outputs (port units)
Y_COIL_CURRENT_A = 0
Y_BALL_POSITION_MM = 1
Y_HSV_FLOW_LPM = 2  # net HSV flow into the working line (cylinder) [L/min]
Y_CYLINDER_PRESSURE_BAR = 3
Y_PISTON_POSITION_MM = 4
Y_PISTON_VELOCITY_MPS = 5
Y_CLUTCH_FORCE_N = 6  # normal force on the clutch plates [N], >= 0
Y_SUPPLY_PRESSURE_BAR = 7
NY = 8

# packed parameters: the HSV's, then the cylinder's
P_CYL = hsv.NP  # offset of the cylinder parameters
NP = hsv.NP + cyl.NP


@kernel
def rhs(t: float, x: FloatArray, u: FloatArray, p: FloatArray, dx: FloatArray) -> None:
    """(7)-(10) coupled: HSV magnetic circuit and ball, its port flows into the cylinder, the piston."""
    xh = x[:X_CYL]
    xc = x[X_CYL:]
    ph = p[:P_CYL]
    pc = p[P_CYL:]
    ps = PA_PER_BAR * u[U_SUPPLY_PRESSURE_BAR]
    hsv_derivs(t, xh, ph, 0.01 * u[U_DUTY_PCT], u[U_HSV_ENABLE], u[U_SUPPLY_VOLTAGE_V], ps, dx[:X_CYL])
    q_in, q_out = hsv_port_flows(xh, ph, ps, xc[cyl.X_PC])  # (9) at the cylinder pressure
    cyl_derivs(xc, pc, q_in - q_out, u[U_REVERSING_VALVE], dx[X_CYL:])  # (10)


@kernel
def post_step(t: float, x: FloatArray, u: FloatArray, p: FloatArray) -> None:
    """PWM latch, ball end stops, flux >= 0; cavitation clamp, piston end stops."""
    hsv_post(t, x[:X_CYL], p[:P_CYL], 0.01 * u[U_DUTY_PCT], PA_PER_BAR * u[U_SUPPLY_PRESSURE_BAR])
    cyl_post(x[X_CYL:], p[P_CYL:])


@kernel
def outputs(t: float, x: FloatArray, u: FloatArray, p: FloatArray, y: FloatArray) -> None:
    xh = x[:X_CYL]
    xc = x[X_CYL:]
    ph = p[:P_CYL]
    pc = p[P_CYL:]
    q_in, q_out = hsv_port_flows(xh, ph, PA_PER_BAR * u[U_SUPPLY_PRESSURE_BAR], xc[cyl.X_PC])
    y[Y_COIL_CURRENT_A] = hsv_current(t, xh, ph, u[U_HSV_ENABLE], u[U_SUPPLY_VOLTAGE_V])
    y[Y_BALL_POSITION_MM] = 1e3 * hsv_ball_position(xh, ph)
    y[Y_HSV_FLOW_LPM] = (q_in - q_out) / M3S_PER_LPM
    y[Y_CYLINDER_PRESSURE_BAR] = xc[cyl.X_PC] / PA_PER_BAR
    y[Y_PISTON_POSITION_MM] = 1e3 * xc[cyl.X_XP]
    y[Y_PISTON_VELOCITY_MPS] = xc[cyl.X_VP]
    y[Y_CLUTCH_FORCE_N] = contact_force(xc[cyl.X_XP], xc[cyl.X_VP], pc)
    y[Y_SUPPLY_PRESSURE_BAR] = u[U_SUPPLY_PRESSURE_BAR]


@kernel
def net_flow(x: FloatArray, u: FloatArray, p: FloatArray) -> float:
    """Net flow into the cylinder volume [m^3/s]: HSV net flow minus leakage and reversing valve."""
    xh = x[:X_CYL]
    xc = x[X_CYL:]
    q_in, q_out = hsv_port_flows(xh, p[:P_CYL], PA_PER_BAR * u[U_SUPPLY_PRESSURE_BAR], xc[cyl.X_PC])
    return q_in - q_out - cyl_release_flow(xc[cyl.X_PC], u[U_REVERSING_VALVE], p[P_CYL:])


@kernel
def advance(t: float, x: FloatArray, u: FloatArray, p: FloatArray, h: float, n: int,
            w: FloatArray) -> float:  # pragma: no cover - compiled
    """:func:`post_step`, then n x (ODE3 substep of h + :func:`post_step`); returns the end time."""
    post_step(t, x, u, p)
    return ode3_substeps(rhs, post_step, t, x, u, p, h, n, w)


def default_params() -> Params:
    """hsv.yaml and clutch_actuator.yaml merged, names prefixed ``hsv.`` / ``cylinder.``."""
    return merge(load_params(HSV_YAML), load_params(CYLINDER_YAML))


def merge(hsv_params: Params, cyl_params: Params) -> Params:
    entries = {f"hsv.{k}": hsv_params.meta(k) for k in hsv_params}
    entries.update({f"cylinder.{k}": cyl_params.meta(k) for k in cyl_params})
    return Params(entries, f"{hsv_params.origin} + {cyl_params.origin}")


def split(params: Params) -> tuple[Params, Params]:
    """(HSV params, cylinder params) of a merged parameter set."""
    parts: dict[str, dict[str, Any]] = {"hsv": {}, "cylinder": {}}
    for k in params:
        prefix, _, name = k.partition(".")
        if prefix not in parts or not name:
            raise ConfigError(f'{params.origin}: parameter "{k}" must start with "hsv." or "cylinder.".')
        parts[prefix][name] = params.meta(k)
    return Params(parts["hsv"], f"{params.origin} [hsv]"), Params(parts["cylinder"], f"{params.origin} [cylinder]")


def pack(params: Params) -> FloatArray:
    """Packed SI vector: the HSV's then the cylinder's."""
    hp, cp = split(params)
    return np.concatenate([hsv.pack(hp), cyl.pack(cp)])


def substep_s(params: Params) -> float:
    """Coupled substep [s]: the smaller of the components' ``substep_s``; in averaged mode the HSV
    has no fast state (its opening lag is slow), so the cylinder's alone."""
    hp, cp = split(params)
    ph = hsv.pack(hp)
    h_cyl = float(cyl.pack(cp)[cyl.P_H])
    if ph[hsv.P_MODE] == hsv.MODE_AVERAGED:
        return h_cyl
    return min(float(ph[hsv.P_H]), h_cyl)


def initial_state(p: FloatArray) -> FloatArray:
    """Coil off, ball seated, cylinder at tank pressure, piston on its rest stop."""
    return np.concatenate([hsv.initial_state(p[:P_CYL]), cyl.initial_state(p[P_CYL:])])


def equilibrium_pressure(params: Params, duty_pct: float, supply_bar: float) -> float:
    """Cylinder pressure [Pa] where the averaged eq (9) net flow balances the leakage (bisection)."""
    p = pack(params)
    ph = p[:P_CYL]
    pc_ = p[P_CYL:]
    xh = hsv.initial_state(ph)
    ph = ph.copy()
    ph[hsv.P_MODE] = hsv.MODE_AVERAGED
    xh[hsv.X_AVG] = min(1.0, max(0.0, 0.01 * duty_pct))
    ps = PA_PER_BAR * supply_bar
    lo, hi = 0.0, ps
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        q_in, q_out = hsv_port_flows(xh, ph, ps, mid)
        if q_in - q_out - cyl_release_flow(mid, 0.0, pc_) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def operating_point(params: Params, duty_pct: float, supply_bar: float) -> tuple[OperatingPoint, float]:
    """(eq 13 operating point, p_c0 [Pa]) at a steady duty: p_c0 from eq (9), x_p from eq (10), k1/k2 from eq (11)."""
    hp, cp = split(params)
    pc0 = equilibrium_pressure(params, duty_pct, supply_bar)
    gains = hsv.flow_gains(hp, 0.01 * duty_pct, pc0, PA_PER_BAR * supply_bar)
    return OperatingPoint(gains.k1, gains.k2, cyl.static_position(cp, pc0)), pc0


def linearised_tf(params: Params, duty_pct: float, supply_bar: float) -> tuple[FloatArray, FloatArray]:
    """Eq (13) duty (0..1) -> x_p [m] at the steady state of ``duty_pct``, from the merged parameters."""
    _, cp = split(params)
    op, _ = operating_point(params, duty_pct, supply_bar)
    return cyl.linearised_tf(cp, op)


class ClutchHydraulics(CompiledModel):
    """HSV + clutch cylinder, eqs (7)-(10), one compiled loop per rig step."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "duty_pct": Port("%", 0.0, "HSV PWM duty 0-100"),
        "hsv_enable": Port("0/1", 1.0, "HSV driver enable"),
        "reversing_valve": Port("0/1", 0.0, "1 releases the cylinder to the tank (reversing valve 10 energised)"),
        "supply_voltage_v": Port("V", 14.0, "HSV driver supply (paper: 14 V)"),
        "supply_pressure_bar": Port("bar", 20.0, "line pressure at the HSV supply port (default from hsv.yaml)"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "coil_current_a": Port("A", 0.0, "HSV coil current (PWM mean in averaged mode)"),
        "ball_position_mm": Port("mm", 0.0, "HSV ball displacement (mean in averaged mode)"),
        "hsv_flow_lpm": Port("L/min", 0.0, "net HSV flow into the cylinder line"),
        "cylinder_pressure_bar": Port("bar", 0.0, "clutch cylinder pressure (gauge)"),
        "piston_position_mm": Port("mm", 0.0, "piston displacement"),
        "piston_velocity_mps": Port("m/s", 0.0, "piston velocity"),
        "clutch_force_n": Port("N", 0.0, "normal force on the clutch plates, >= 0"),
        "supply_pressure_bar": Port("bar", 20.0, "supply pressure (echo)"),
    }
    PARAMS_FILE: ClassVar[Path | None] = None

    @classmethod
    def resolve_params(cls, params: Params | Mapping[str, Any] | str | Path | None) -> Params:
        if isinstance(params, Params):
            return params
        if isinstance(params, str | Path):
            raise ConfigError(f"{params}: ClutchHydraulics takes hsv.yaml + clutch_actuator.yaml; pass overrides instead.")
        base = default_params()
        if params:
            return base.with_overrides(params, f"{cls.__name__} overrides")
        return base

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    INPUT_ORDER = ("duty_pct", "hsv_enable", "reversing_valve", "supply_voltage_v", "supply_pressure_bar")  # U_*
    OUTPUT_ORDER = ("coil_current_a", "ball_position_mm", "hsv_flow_lpm", "cylinder_pressure_bar",
                    "piston_position_mm", "piston_velocity_mps", "clutch_force_n", "supply_pressure_bar")  # Y_*
    STATE_NAMES = ("flux_wb", "ball_position_m", "ball_velocity_mps", "avg_opening", "duty_latched", "pwm_period",
                   "pressure_pa", "piston_position_m", "piston_velocity_mps")

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        return pack(params), substep_s(params)

    def param_defaults(self, params: Params) -> dict[str, float]:
        return {"supply_pressure_bar": params.number("hsv.supply_pressure_bar", minimum=0.0)}
