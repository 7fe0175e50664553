"""Hydraulic actuator (cylinder and piston) of the FHEV wet main clutch: seed 000 section 4.2, eqs (10)-(13).

Eq (10), with the cylinder volume growing with the piston travel and the clutch pack added::

    m_p x_p'' = p_c A_p - K_p (x_p + x_p0) - B_0 x_p' - F_c
    dp_c/dt   = beta / (V_0 + A_p x_p) (Q_net - A_p x_p' - Q_leak - Q_rv)

- free travel: the clutch plates touch once the piston has moved the clearance delta; after that the
  pack acts as a contact spring and damper, ``F_c = max(0, k_c (x_p - delta) + c_c x_p')``, which is
  also the clutch normal force (0 during the free travel, never negative);
- travel limits ``[0, x_max]`` (the piston's rest stop and the pack fully compressed) as end stops;
- ``Q_leak = c_leak p_c``: laminar leakage past the piston seals to the tank;
- ``Q_rv``: the reversing valve (Fig 5, valve 10), energised to release the clutch, connects the
  cylinder to the tank through an orifice sized by its rated flow at a rated pressure drop;
- cavitation: the pressure is clamped at ``min_pressure_bar`` (0 bar gauge, the tank pressure: below
  it the dissolved air comes out), inside :func:`derivs` (no further fall) and in :func:`post`; the
  volume of the vapour/air pocket is neglected.

The linearised transfer function duty -> piston displacement, eq (13) (Fig 6), is
:func:`linearised_tf`, built from the same parameters and the valve gains of eq (11) at an
operating point (:class:`OperatingPoint`).

Stand-alone (:class:`ClutchActuator`): ``input_mode: flow`` takes the net valve flow into the
cylinder as input; ``input_mode: pressure`` imposes the cylinder pressure (piston mechanics only).
Units: ``u`` in port units (L/min, bar, 0/1); states and packed parameters SI (Pa, m, m/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from plant_models.compiled import CompiledModel, Kernels
from plant_models.fhev.hsv import M3S_PER_LPM, PA_PER_BAR, orifice_flow
from plant_models.integrators import FloatArray, kernel, ode3_substeps
from rig.errors import ConfigError
from rig.model import Params, Port

INPUT_FLOW = 0.0
INPUT_PRESSURE = 1.0
INPUT_MODES = {"flow": INPUT_FLOW, "pressure": INPUT_PRESSURE}

# states
X_PC = 0  # cylinder pressure p_c [Pa, gauge]
X_XP = 1  # piston displacement x_p [m]
X_VP = 2  # piston velocity [m/s]
NX = 3

# inputs (port units)
U_FLOW_LPM = 0  # net flow into the cylinder from the valve (input_mode flow) [L/min]
U_PRESSURE_BAR = 1  # imposed cylinder pressure (input_mode pressure) [bar]
U_REVERSING_VALVE = 2  # 1 releases the cylinder to the tank [0/1]
NU = 3

# outputs (port units)
Y_CYLINDER_PRESSURE_BAR = 0
Y_PISTON_POSITION_MM = 1
Y_PISTON_VELOCITY_MPS = 2
Y_CLUTCH_FORCE_N = 3
Y_RELEASE_FLOW_LPM = 4  # leakage + reversing-valve flow to the tank [L/min]
NY = 5

# packed parameters (SI)
P_AP = 0  # piston area [m^2]
P_MP = 1  # piston mass [kg]
P_KP = 2  # return spring stiffness [N/m]
P_XP0 = 3  # return spring initial compression [m]
P_B0 = 4  # viscous damping [N s/m]
P_DELTA = 5  # free travel (plate clearance) [m]
P_KC = 6  # clutch pack contact stiffness [N/m]
P_CC = 7  # clutch pack contact damping [N s/m]
P_XMAX = 8  # piston travel limit [m]
P_V0 = 9  # dead volume [m^3]
P_BETA = 10  # bulk modulus [Pa]
P_CLEAK = 11  # leakage conductance [m^3/s/Pa]
P_KRV = 12  # reversing-valve orifice coefficient [m^3/s/sqrt(Pa)]
P_DPLAM = 13  # laminar transition of the reversing-valve orifice [Pa]
P_PMIN = 14  # cavitation clamp [Pa]
P_INPUT_MODE = 15
P_H = 16  # substep [s]
NP = 17


@kernel
def contact_force(xp: float, vp: float, p: FloatArray) -> float:
    """Clutch normal force on the plates [N]: 0 in the free travel, then the pack's spring-damper, >= 0."""
    if xp <= p[P_DELTA]:
        return 0.0
    return float(max(0.0, p[P_KC] * (xp - p[P_DELTA]) + p[P_CC] * vp))


@kernel
def release_flow(pc: float, rv: float, p: FloatArray) -> float:
    """Flow from the cylinder to the tank [m^3/s]: seal leakage, plus the reversing valve when energised."""
    q = p[P_CLEAK] * pc
    if rv >= 0.5:
        q += orifice_flow(p[P_KRV], pc, p[P_DPLAM])
    return float(q)


@kernel
def derivs(x: FloatArray, p: FloatArray, q_net: float, rv: float, dx: FloatArray) -> None:
    """(10) d/dt of (p_c, x_p, x_p') for a net valve flow q_net [m^3/s] into the cylinder. Composite-callable."""
    pc = x[X_PC]
    xp = x[X_XP]
    vp = x[X_VP]
    f = pc * p[P_AP] - p[P_KP] * (xp + p[P_XP0]) - p[P_B0] * vp - contact_force(xp, vp, p)  # (10)
    if (xp <= 0.0 and vp <= 0.0 and f < 0.0) or (xp >= p[P_XMAX] and vp >= 0.0 and f > 0.0):
        f = 0.0  # resting on a stop, pushed into it
    dpc = p[P_BETA] / (p[P_V0] + p[P_AP] * xp) * (q_net - release_flow(pc, rv, p) - p[P_AP] * vp)  # (10)
    if pc <= p[P_PMIN] and dpc < 0.0:
        dpc = 0.0  # cavitation: the pressure does not fall below the clamp
    dx[X_PC] = dpc
    dx[X_XP] = vp
    dx[X_VP] = f / p[P_MP]


@kernel
def post(x: FloatArray, p: FloatArray) -> None:
    """After each substep: cavitation clamp and piston end stops (velocity zeroed)."""
    if x[X_PC] < p[P_PMIN]:
        x[X_PC] = p[P_PMIN]
    if x[X_XP] < 0.0:
        x[X_XP] = 0.0
        x[X_VP] = max(0.0, x[X_VP])
    elif x[X_XP] > p[P_XMAX]:
        x[X_XP] = p[P_XMAX]
        x[X_VP] = min(0.0, x[X_VP])


@kernel
def rhs(t: float, x: FloatArray, u: FloatArray, p: FloatArray, dx: FloatArray) -> None:
    """Stand-alone kernel: a flow input, or an imposed pressure (then dp_c/dt = 0, set in post_step)."""
    derivs(x, p, M3S_PER_LPM * u[U_FLOW_LPM], u[U_REVERSING_VALVE], dx)
    if p[P_INPUT_MODE] == INPUT_PRESSURE:
        dx[X_PC] = 0.0


@kernel
def post_step(t: float, x: FloatArray, u: FloatArray, p: FloatArray) -> None:
    if p[P_INPUT_MODE] == INPUT_PRESSURE:
        x[X_PC] = PA_PER_BAR * u[U_PRESSURE_BAR]
    post(x, p)


@kernel
def cylinder_outputs(x: FloatArray, p: FloatArray, y: FloatArray, k: int) -> None:
    """Write pressure, position, velocity, clutch force at y[k:k+4] (port units). Composite-callable."""
    y[k] = x[X_PC] / PA_PER_BAR
    y[k + 1] = 1e3 * x[X_XP]
    y[k + 2] = x[X_VP]
    y[k + 3] = contact_force(x[X_XP], x[X_VP], p)


@kernel
def outputs(t: float, x: FloatArray, u: FloatArray, p: FloatArray, y: FloatArray) -> None:
    cylinder_outputs(x, p, y, Y_CYLINDER_PRESSURE_BAR)
    y[Y_RELEASE_FLOW_LPM] = release_flow(x[X_PC], u[U_REVERSING_VALVE], p) / M3S_PER_LPM


@kernel
def advance(t: float, x: FloatArray, u: FloatArray, p: FloatArray, h: float, n: int,
            w: FloatArray) -> float:  # pragma: no cover - compiled
    """:func:`post_step`, then n x (ODE3 substep of h + :func:`post_step`); returns the end time."""
    post_step(t, x, u, p)
    return ode3_substeps(rhs, post_step, t, x, u, p, h, n, w)


def input_mode_code(params: Params) -> float:
    mode = params["input_mode"]
    if mode not in INPUT_MODES:
        raise ConfigError(f'{params.origin}: parameter "input_mode" must be "flow" or "pressure", but got "{mode}".')
    return INPUT_MODES[mode]


def pack(params: Params) -> FloatArray:
    """Packed SI parameter vector of the cylinder from its YAML (engineering units there)."""
    p = np.zeros(NP)
    p[P_AP] = 1e-4 * params.number("piston_area_cm2", minimum=1e-3)
    p[P_MP] = params.number("piston_mass_kg", minimum=1e-4)
    p[P_KP] = 1e3 * params.number("return_spring_n_per_mm", minimum=0.0)
    p[P_XP0] = 1e-3 * params.number("return_spring_preload_mm", minimum=0.0)
    p[P_B0] = params.number("viscous_damping_ns_per_m", minimum=0.0)
    p[P_DELTA] = 1e-3 * params.number("free_travel_mm", minimum=0.0)
    p[P_KC] = 1e3 * params.number("pack_stiffness_n_per_mm", minimum=0.0)
    p[P_CC] = params.number("pack_damping_ns_per_m", minimum=0.0)
    p[P_XMAX] = 1e-3 * params.number("max_travel_mm", minimum=1e-3)
    if p[P_XMAX] <= p[P_DELTA]:
        raise ConfigError(
            f'{params.origin}: expected parameter "max_travel_mm" greater than free_travel_mm '
            f"{1e3 * p[P_DELTA]}, but got {1e3 * p[P_XMAX]}."
        )
    p[P_V0] = 1e-6 * params.number("dead_volume_cm3", minimum=1e-3)
    p[P_BETA] = 1e6 * params.number("bulk_modulus_mpa", minimum=1.0)
    p[P_CLEAK] = M3S_PER_LPM / PA_PER_BAR * params.number("leakage_lpm_per_bar", minimum=0.0)
    q_rv = M3S_PER_LPM * params.number("reversing_valve_flow_lpm", minimum=0.0)
    dp_rv = PA_PER_BAR * params.number("reversing_valve_dp_bar", minimum=1e-3)
    p[P_KRV] = q_rv / math.sqrt(dp_rv)
    p[P_DPLAM] = PA_PER_BAR * params.number("laminar_dp_bar", minimum=1e-6)
    p[P_PMIN] = PA_PER_BAR * params.number("min_pressure_bar", minimum=-1.0, maximum=1.0)
    p[P_INPUT_MODE] = input_mode_code(params)
    p[P_H] = params.number("substep_s", minimum=1e-8, maximum=1e-3)
    return p


def initial_state(p: FloatArray) -> FloatArray:
    """Released clutch: tank pressure, piston on its rest stop."""
    x = np.zeros(NX)
    x[X_PC] = max(0.0, p[P_PMIN])
    return x


@dataclass(frozen=True)
class OperatingPoint:
    """Where eq (13) is linearised: valve gains of eq (11) and the piston position.

    k1 [m^3/s per unit duty], k2 [m^3/s/Pa] (Q_net = k1 tau - k2 p_c, eq 12), x_p [m].
    """

    k1: float
    k2: float
    xp: float


def linearised_tf(params: Params, op: OperatingPoint) -> tuple[FloatArray, FloatArray]:
    """Eq (13): X_p(s) / tau(s) = A_p beta k1 / ((s V + k2' beta)(m_p s^2 + B s + K) + s A_p^2 beta).

    From the same parameters as the nonlinear model: V = V_0 + A_p x_p at the operating point,
    k2' = k2 + c_leak (the seal leakage is a pressure-proportional outflow like k2), and, when the
    operating point is past the free travel, K = K_p + k_c and B = B_0 + c_c (the pack in
    contact); else K = K_p, B = B_0 as printed. Returns (num, den), highest power of s first;
    x_p in m per unit duty (tau in 0..1).
    """
    p = pack(params)
    ap, beta, m = p[P_AP], p[P_BETA], p[P_MP]
    vol = p[P_V0] + ap * op.xp
    k2 = op.k2 + p[P_CLEAK]
    contact = op.xp > p[P_DELTA]
    stiff = p[P_KP] + (p[P_KC] if contact else 0.0)
    damp = p[P_B0] + (p[P_CC] if contact else 0.0)
    den = np.polymul([vol, k2 * beta], [m, damp, stiff])
    den = np.polyadd(den, [ap * ap * beta, 0.0])
    num = np.array([ap * beta * op.k1])
    return num, np.asarray(den, dtype=float)


def static_position(params: Params, pc_pa: float) -> float:
    """Piston displacement [m] in equilibrium at pressure p_c: the return spring, then the pack."""
    p = pack(params)
    f = pc_pa * p[P_AP] - p[P_KP] * p[P_XP0]
    if f <= 0.0:
        return 0.0
    x = f / p[P_KP] if p[P_KP] > 0.0 else math.inf
    if x > p[P_DELTA]:
        x = (f + p[P_KC] * p[P_DELTA]) / (p[P_KP] + p[P_KC])
    return min(x, float(p[P_XMAX]))


class ClutchActuator(CompiledModel):
    """The cylinder alone (eq 10), fed by a net flow or held at an imposed pressure."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "flow_in_lpm": Port("L/min", 0.0, "net valve flow into the cylinder (input_mode flow)"),
        "pressure_bar": Port("bar", 0.0, "imposed cylinder pressure (input_mode pressure)"),
        "reversing_valve": Port("0/1", 0.0, "1 releases the cylinder to the tank"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "cylinder_pressure_bar": Port("bar", 0.0, "cylinder pressure p_c (gauge)"),
        "piston_position_mm": Port("mm", 0.0, "piston displacement x_p"),
        "piston_velocity_mps": Port("m/s", 0.0, "piston velocity"),
        "clutch_force_n": Port("N", 0.0, "normal force on the clutch plates, >= 0"),
        "release_flow_lpm": Port("L/min", 0.0, "leakage + reversing-valve flow to the tank"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("clutch_actuator.yaml")

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    INPUT_ORDER = ("flow_in_lpm", "pressure_bar", "reversing_valve")  # U_*
    OUTPUT_ORDER = ("cylinder_pressure_bar", "piston_position_mm", "piston_velocity_mps", "clutch_force_n",
                    "release_flow_lpm")  # Y_*
    STATE_NAMES = ("pressure_pa", "piston_position_m", "piston_velocity_mps")

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_H])
