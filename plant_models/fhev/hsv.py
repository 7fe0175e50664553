"""PWM high-speed solenoid valve (HSV) of the FHEV main-clutch hydraulics: seed 000 section 4.1, eqs (7)-(9).

A normally closed two-position three-port ball valve (Fig 5, valve 9). The ball sits on the supply
seat when the coil is off, so the working port (the clutch cylinder) is connected to the recycle
port (tank); energised, the armature pulls the ball onto the recycle seat and the supply port feeds
the working port. Three parts, as in the paper:

- magnetic circuit (7), flux as state: ``U = R_cir i + N dPhi/dt``,
  ``N i = Phi (R_delta(x) + R_iron)``, ``R_delta = (g_max - x_s + g_ser) / (mu0 A)``,
  ``R_iron = L_m / (mu0 mu_r A)`` (the ``H_m L_m`` term with linear iron),
  ``F_mag = Phi^2 / (2 mu0 A)``;
- ball valve (8): ``m_s x_s'' = F_mag + A_0 p_s - K_s (x_s + x_s0) - C_v x_s'``, travel limits
  ``[0, x_max]`` as end stops;
- fluid model (9): orifice flows ``Q = C_d A sqrt(2 dp / rho)`` through the supply port
  (``A_in = A_d x_s / x_max``) and the recycle port (``A_out = A_d (1 - x_s / x_max)``), sign-aware,
  with laminar regularisation ``dp / (dp^2 + dp_lam^2)^(1/4)`` so the kernel stays smooth at dp = 0.

Driver (switched mode): a PWM at ``pwm_frequency_hz`` puts the supply voltage (14 V) on the coil
during the on-time and ``off_voltage_v`` during the off-time. The paper's "14 V pulsed voltage"
(4.3.1, Fig 7) is a unipolar 0/14 V pulse: the driver freewheels (U = 0, the current decays through
the coil resistance) in the off-time; a negative ``off_voltage_v`` models a fast-discharge (reverse
voltage / zener) driver, whose current stops at zero (the diode blocks). The duty is latched at the
start of each PWM period, as a microcontroller PWM's shadow register does.

Averaged mode (eq 9 as printed, with the duty tau): the opening fraction ``s`` follows the duty
through a first-order lag ``avg_lag_s`` (the mean latency of a duty change through the PWM), and
``Q_in = s C_d A_d sqrt(2 (p_s - p_c) / rho)``, ``Q_out = (1 - s) C_d A_d sqrt(2 p_c / rho)``. The
coil and ball states are then held; the coil current reported is the mean ``U_mean / R_cir`` and
the ball position ``s x_max``.

Discrete logic is in :func:`post_step` after every substep: duty latch at each PWM period start,
ball end stops (clamp; the velocity reversed by the restitution, zero by default, or zeroed when the
rebound is too small for the substep to resolve), flux >= 0. Inside :func:`rhs`, a ball resting on
a stop with the net force pushing it into the stop does not accelerate, so the stop is not
penetrated within a substep. :func:`advance` runs n x (ODE3 substep + post_step) compiled.

Hot functions are compiled by :func:`kernel` (numba without reference counting, see there). The
coupled model (:mod:`plant_models.fhev.hydraulics`) calls :func:`derivs`, :func:`port_flows`,
:func:`post`, :func:`current_output` and :func:`ball_position` with the cylinder pressure.

Units: the input vector ``u`` is in its port units (%, 0/1, V, bar); the packed parameters ``p``
and the states are SI (Wb, m, m/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from plant_models.compiled import CompiledModel, Kernels
from plant_models.integrators import FloatArray, kernel, ode3_substeps
from rig.errors import ConfigError
from rig.model import Params, Port

MU0 = 4.0e-7 * math.pi  # vacuum permeability [H/m]
PA_PER_BAR = 1.0e5
M3S_PER_LPM = 1.0 / 60000.0

MODE_SWITCHED = 0.0
MODE_AVERAGED = 1.0
MODES = {"switched": MODE_SWITCHED, "averaged": MODE_AVERAGED}

# states
X_PHI = 0  # magnetic flux Phi_m [Wb]
X_XS = 1  # ball / armature displacement x_s [m], 0 = on the supply seat (closed)
X_VS = 2  # ball velocity [m/s]
X_AVG = 3  # averaged mode: opening fraction s [-]
X_DUTY = 4  # duty latched at the start of the current PWM period [0..1]
X_PWM_K = 5  # index of the current PWM period (floor(t f_pwm)) [-]
NX = 6

# inputs (port units)
U_DUTY_PCT = 0  # PWM duty [%], 0..100
U_HSV_ENABLE = 1  # driver enable [0/1]
U_SUPPLY_VOLTAGE_V = 2  # driver supply voltage [V]
U_SUPPLY_PRESSURE_BAR = 3  # supply-port pressure p_s [bar]
U_LOAD_PRESSURE_BAR = 4  # working-port pressure p_c (stand-alone: a fixed load) [bar]
NU = 5

# outputs (port units)
Y_COIL_CURRENT_A = 0
Y_BALL_POSITION_MM = 1
Y_HSV_FLOW_LPM = 2  # net flow out of the working port Q_net = Q_in - Q_out [L/min]
Y_SUPPLY_FLOW_LPM = 3  # Q_in [L/min]
Y_RECYCLE_FLOW_LPM = 4  # Q_out [L/min]
Y_MAGNETIC_FORCE_N = 5
Y_COIL_VOLTAGE_V = 6
Y_SUPPLY_PRESSURE_BAR = 7
NY = 8

# packed parameters (SI)
P_MODE = 0
P_PWM_F = 1  # [Hz]
P_U_OFF = 2  # [V]
P_N = 3  # coil turns [-]
P_R = 4  # coil resistance [ohm]
P_MU0A = 5  # mu0 * pole area [H m]
P_GMAX = 6  # max air gap [m]
P_GSER = 7  # series equivalent air gap [m]
P_RIRON = 8  # iron reluctance [1/H]
P_MS = 9  # moving mass [kg]
P_KS = 10  # return spring stiffness [N/m]
P_XS0 = 11  # spring initial compression [m]
P_CV = 12  # viscous damping [N s/m]
P_A0 = 13  # ball seat area for the supply-pressure force [m^2]
P_XMAX = 14  # ball travel [m]
P_REST = 15  # end-stop restitution [-]
P_KFLOW = 16  # C_d A_d sqrt(2 / rho) [m^3/s / sqrt(Pa)]
P_DPLAM = 17  # laminar transition pressure [Pa]
P_TAVG = 18  # averaged-mode lag [s]
P_H = 19  # substep [s]
NP = 20


@kernel
def air_gap_reluctance(xs: float, p: FloatArray) -> float:
    """(7) R_delta = (g_max - x_s + g_ser) / (mu0 A) [1/H]."""
    return float((p[P_GMAX] - xs + p[P_GSER]) / p[P_MU0A])


@kernel
def coil_current(phi: float, xs: float, p: FloatArray) -> float:
    """(7) i = Phi (R_delta + R_iron) / N [A]."""
    return float(phi * (air_gap_reluctance(xs, p) + p[P_RIRON]) / p[P_N])


@kernel
def magnetic_force(phi: float, p: FloatArray) -> float:
    """(7) F_mag = Phi^2 / (2 mu0 A) [N]."""
    return float(phi * phi / (2.0 * p[P_MU0A]))


@kernel
def orifice_flow(k: float, dp: float, dp_lam: float) -> float:
    """(9) sign-aware orifice flow k sqrt(|dp|) sign(dp), laminar (linear) for |dp| << dp_lam [m^3/s].

    ``k = C_d A sqrt(2 / rho)``; written ``k dp / (dp^2 + dp_lam^2)^(1/4)``, smooth at dp = 0.
    """
    return k * dp / math.sqrt(math.sqrt(dp * dp + dp_lam * dp_lam))


@kernel
def opening(x: FloatArray, p: FloatArray) -> float:
    """Supply-port opening fraction: x_s / x_max (switched) or s (averaged), within [0, 1]."""
    s = x[X_AVG] if p[P_MODE] == MODE_AVERAGED else x[X_XS] / p[P_XMAX]
    return float(min(1.0, max(0.0, s)))


@kernel
def port_flows(x: FloatArray, p: FloatArray, ps: float, pc: float) -> tuple[float, float]:
    """(9) (Q_in, Q_out) [m^3/s]: supply -> working port, working port -> recycle (tank, 0 bar).

    ps, pc [Pa]. In averaged mode this is eq (9) as printed, with s in place of tau.
    """
    s = opening(x, p)
    q_in = s * orifice_flow(p[P_KFLOW], ps - pc, p[P_DPLAM])
    q_out = (1.0 - s) * orifice_flow(p[P_KFLOW], pc, p[P_DPLAM])
    return q_in, q_out


@kernel
def coil_voltage(t: float, x: FloatArray, p: FloatArray, enable: float, volt: float) -> float:
    """Driver output [V]: supply voltage during the PWM on-time of the latched duty, else the off voltage."""
    if enable < 0.5:
        return float(p[P_U_OFF])
    d = x[X_DUTY]
    if d >= 1.0:
        return volt
    if d <= 0.0:
        return float(p[P_U_OFF])
    phase = t * p[P_PWM_F] - x[X_PWM_K]
    if 0.0 <= phase < d:
        return volt
    return float(p[P_U_OFF])


@kernel
def derivs(t: float, x: FloatArray, p: FloatArray, duty: float, enable: float, volt: float,
           ps: float, dx: FloatArray) -> None:
    """d/dt of the HSV states, eqs (7)-(8); duty [0..1], volt [V], ps [Pa]. Composite-callable."""
    dx[X_DUTY] = 0.0
    dx[X_PWM_K] = 0.0
    if p[P_MODE] == MODE_AVERAGED:
        target = min(1.0, max(0.0, duty)) if enable >= 0.5 else 0.0
        dx[X_AVG] = (target - x[X_AVG]) / p[P_TAVG]
        dx[X_PHI] = 0.0
        dx[X_XS] = 0.0
        dx[X_VS] = 0.0
        return
    dx[X_AVG] = 0.0
    phi = x[X_PHI]
    xs = x[X_XS]
    v = x[X_VS]
    u = coil_voltage(t, x, p, enable, volt)
    i = coil_current(phi, xs, p)
    dphi = (u - p[P_R] * i) / p[P_N]  # (7) Phi = int (U - i R_cir) / N
    if phi <= 0.0 and dphi < 0.0:
        dphi = 0.0  # the driver's diode blocks a reverse current
    dx[X_PHI] = dphi
    # (8) F_mag + F_s - F_sp - F_h, F_s = A_0 p_s, F_sp = K_s (x_s + x_s0), F_h = C_v x_s'
    f = magnetic_force(phi, p) + p[P_A0] * ps - p[P_KS] * (xs + p[P_XS0]) - p[P_CV] * v
    if (xs <= 0.0 and v <= 0.0 and f < 0.0) or (xs >= p[P_XMAX] and v >= 0.0 and f > 0.0):
        f = 0.0  # resting on a stop, pushed into it
    dx[X_XS] = v
    dx[X_VS] = f / p[P_MS]


@kernel
def ball_force(x: FloatArray, p: FloatArray, ps: float) -> float:
    """(8) net force on the ball at rest (no damping), opening positive [N]; ps [Pa]."""
    return float(magnetic_force(x[X_PHI], p) + p[P_A0] * ps - p[P_KS] * (x[X_XS] + p[P_XS0]))


@kernel
def post(t: float, x: FloatArray, p: FloatArray, duty: float, ps: float) -> None:
    """After each substep (t = its end time): PWM duty latch, ball end stops, flux >= 0.

    On a seat the ball rebounds with ``restitution`` x its impact speed, unless the force pressing
    it onto the seat would bring it back within two substeps: then it stays (a rebound the substep
    cannot resolve would chatter forever at the a h speed scale).
    """
    k = math.floor(t * p[P_PWM_F])
    if k != x[X_PWM_K]:
        x[X_PWM_K] = k
        x[X_DUTY] = min(1.0, max(0.0, duty))
    if p[P_MODE] == MODE_AVERAGED:
        x[X_AVG] = min(1.0, max(0.0, x[X_AVG]))
        return
    if x[X_PHI] < 0.0:
        x[X_PHI] = 0.0
    if x[X_XS] < 0.0:
        x[X_XS] = 0.0
        if x[X_VS] < 0.0:
            v = -p[P_REST] * x[X_VS]
            push = -ball_force(x, p, ps)  # onto the supply seat
            x[X_VS] = 0.0 if push > 0.0 and v * p[P_MS] < push * p[P_H] else v
    elif x[X_XS] > p[P_XMAX]:
        x[X_XS] = p[P_XMAX]
        if x[X_VS] > 0.0:
            v = -p[P_REST] * x[X_VS]
            push = ball_force(x, p, ps)  # onto the recycle seat
            x[X_VS] = 0.0 if push > 0.0 and -v * p[P_MS] < push * p[P_H] else v


@kernel
def rhs(t: float, x: FloatArray, u: FloatArray, p: FloatArray, dx: FloatArray) -> None:
    """Stand-alone kernel: the HSV with a fixed load pressure (the load only sets the flows)."""
    derivs(t, x, p, 0.01 * u[U_DUTY_PCT], u[U_HSV_ENABLE], u[U_SUPPLY_VOLTAGE_V],
           PA_PER_BAR * u[U_SUPPLY_PRESSURE_BAR], dx)


@kernel
def post_step(t: float, x: FloatArray, u: FloatArray, p: FloatArray) -> None:
    post(t, x, p, 0.01 * u[U_DUTY_PCT], PA_PER_BAR * u[U_SUPPLY_PRESSURE_BAR])


@kernel
def mean_current(x: FloatArray, p: FloatArray, enable: float, volt: float) -> float:
    """Averaged mode: mean coil current of the PWM in steady state, U_mean / R_cir [A], >= 0."""
    if enable < 0.5:
        return float(max(0.0, p[P_U_OFF] / p[P_R]))
    d = x[X_DUTY]
    return float(max(0.0, (d * volt + (1.0 - d) * p[P_U_OFF]) / p[P_R]))


@kernel
def current_output(t: float, x: FloatArray, p: FloatArray, enable: float, volt: float) -> float:
    """Coil current [A]: from the flux (switched) or the PWM mean (averaged). Composite-callable."""
    if p[P_MODE] == MODE_AVERAGED:
        return mean_current(x, p, enable, volt)
    return coil_current(x[X_PHI], x[X_XS], p)


@kernel
def ball_position(x: FloatArray, p: FloatArray) -> float:
    """Ball displacement [m]: x_s (switched) or the mean s x_max (averaged). Composite-callable."""
    if p[P_MODE] == MODE_AVERAGED:
        return float(x[X_AVG] * p[P_XMAX])
    return float(x[X_XS])


@kernel
def outputs(t: float, x: FloatArray, u: FloatArray, p: FloatArray, y: FloatArray) -> None:
    ps = PA_PER_BAR * u[U_SUPPLY_PRESSURE_BAR]
    pc = PA_PER_BAR * u[U_LOAD_PRESSURE_BAR]
    q_in, q_out = port_flows(x, p, ps, pc)
    enable = u[U_HSV_ENABLE]
    volt = u[U_SUPPLY_VOLTAGE_V]
    y[Y_COIL_CURRENT_A] = current_output(t, x, p, enable, volt)
    y[Y_BALL_POSITION_MM] = 1e3 * ball_position(x, p)
    if p[P_MODE] == MODE_AVERAGED:
        y[Y_MAGNETIC_FORCE_N] = 0.0
        y[Y_COIL_VOLTAGE_V] = y[Y_COIL_CURRENT_A] * p[P_R]
    else:
        y[Y_MAGNETIC_FORCE_N] = magnetic_force(x[X_PHI], p)
        y[Y_COIL_VOLTAGE_V] = coil_voltage(t, x, p, enable, volt)
    y[Y_HSV_FLOW_LPM] = (q_in - q_out) / M3S_PER_LPM
    y[Y_SUPPLY_FLOW_LPM] = q_in / M3S_PER_LPM
    y[Y_RECYCLE_FLOW_LPM] = q_out / M3S_PER_LPM
    y[Y_SUPPLY_PRESSURE_BAR] = u[U_SUPPLY_PRESSURE_BAR]


@kernel
def advance(t: float, x: FloatArray, u: FloatArray, p: FloatArray, h: float, n: int,
            w: FloatArray) -> float:  # pragma: no cover - compiled
    """:func:`post_step`, then n x (ODE3 substep of h + :func:`post_step`); returns the end time."""
    post_step(t, x, u, p)
    return ode3_substeps(rhs, post_step, t, x, u, p, h, n, w)


def mode_code(params: Params) -> float:
    mode = params["mode"]
    if mode not in MODES:
        raise ConfigError(f'{params.origin}: parameter "mode" must be "switched" or "averaged", but got "{mode}".')
    return MODES[mode]


def pack(params: Params) -> FloatArray:
    """Packed SI parameter vector of the HSV from its YAML (engineering units there)."""
    p = np.zeros(NP)
    p[P_MODE] = mode_code(params)
    p[P_PWM_F] = params.number("pwm_frequency_hz", minimum=1.0, maximum=5000.0)
    p[P_U_OFF] = params.number("off_voltage_v", minimum=-100.0, maximum=0.0)
    p[P_N] = params.number("coil_turns", minimum=1.0)
    p[P_R] = params.number("coil_resistance_ohm", minimum=1e-3)
    area = 1e-6 * params.number("pole_area_mm2", minimum=1e-3)
    p[P_MU0A] = MU0 * area
    p[P_GMAX] = 1e-3 * params.number("max_air_gap_mm", minimum=0.0)
    p[P_GSER] = 1e-3 * params.number("series_air_gap_mm", minimum=1e-4)
    mu_r = params.number("iron_relative_permeability", minimum=1.0)
    p[P_RIRON] = 1e-3 * params.number("iron_path_length_mm", minimum=0.0) / (MU0 * mu_r * area)
    p[P_MS] = 1e-3 * params.number("moving_mass_g", minimum=1e-3)
    p[P_KS] = 1e3 * params.number("spring_stiffness_n_per_mm", minimum=0.0)
    p[P_XS0] = 1e-3 * params.number("spring_preload_mm", minimum=0.0)
    p[P_CV] = params.number("viscous_damping_ns_per_m", minimum=0.0)
    p[P_A0] = 1e-6 * params.number("ball_seat_area_mm2", minimum=0.0)
    p[P_XMAX] = 1e-3 * params.number("ball_travel_mm", minimum=1e-3)
    if p[P_XMAX] > p[P_GMAX]:
        raise ConfigError(
            f'{params.origin}: expected parameter "ball_travel_mm" less than or equal to max_air_gap_mm '
            f'{1e3 * p[P_GMAX]}, but got {1e3 * p[P_XMAX]}.'
        )
    p[P_REST] = params.number("ball_restitution", minimum=0.0, maximum=1.0)
    cd = params.number("flow_coefficient", minimum=0.01, maximum=1.0)
    ad = 1e-6 * params.number("throttling_area_mm2", minimum=0.0)
    rho = params.number("oil_density_kg_m3", minimum=100.0, maximum=2000.0)
    p[P_KFLOW] = cd * ad * math.sqrt(2.0 / rho)
    p[P_DPLAM] = PA_PER_BAR * params.number("laminar_dp_bar", minimum=1e-6)
    p[P_TAVG] = params.number("avg_lag_s", minimum=1e-6)
    p[P_H] = params.number("substep_s", minimum=1e-8, maximum=1e-3)
    return p


def initial_state(p: FloatArray) -> FloatArray:
    """Coil off, ball on its supply seat, no PWM period latched yet."""
    x = np.zeros(NX)
    x[X_PWM_K] = -1.0
    return x


@dataclass(frozen=True)
class FlowGains:
    """Eq (11): the linearised net flow Q_net = k1 tau - k2 p_c at (tau0, p_c0)."""

    k1: float  # dQ_net/dtau [m^3/s per unit duty]
    k2: float  # -dQ_net/dp_c [m^3/s/Pa], both ports (see flow_gains)
    k2_printed: float  # the printed k2 (supply port only)


def flow_gains(params: Params, tau0: float, pc0_pa: float, ps_pa: float) -> FlowGains:
    """Eq (11) at the operating point, turbulent orifice form (away from dp = 0).

    The printed k2 keeps only the supply-port term ``tau0 C_d A_d / sqrt(2 rho (p_s - p_c0))``; the
    derivative of eq (9) has the recycle-port term ``(1 - tau0) C_d A_d / sqrt(2 rho p_c0)`` as well,
    which dominates at low pressure. ``k2`` is the full derivative; ``k2_printed`` the printed one.
    """
    cd = params.number("flow_coefficient")
    ad = 1e-6 * params.number("throttling_area_mm2")
    rho = params.number("oil_density_kg_m3")
    dpi = ps_pa - pc0_pa
    if dpi <= 0.0 or pc0_pa <= 0.0:
        raise ConfigError(
            f"{params.origin}: operating point p_c0 = {pc0_pa / PA_PER_BAR} bar must lie strictly between 0 and "
            f"the supply pressure {ps_pa / PA_PER_BAR} bar."
        )
    k1 = cd * ad * math.sqrt(2.0 * dpi / rho) + cd * ad * math.sqrt(2.0 * pc0_pa / rho)
    k2_in = tau0 * cd * ad / math.sqrt(2.0 * rho * dpi)
    k2_out = (1.0 - tau0) * cd * ad / math.sqrt(2.0 * rho * pc0_pa)
    return FlowGains(k1, k2_in + k2_out, k2_in)


class HSV(CompiledModel):
    """The HSV alone, with a fixed load (working-port) pressure; eqs (7)-(9)."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "duty_pct": Port("%", 0.0, "PWM duty 0-100"),
        "hsv_enable": Port("0/1", 1.0, "driver enable; 0 leaves the coil unpowered"),
        "supply_voltage_v": Port("V", 14.0, "driver supply voltage (paper: 14 V)"),
        "supply_pressure_bar": Port("bar", 20.0, "supply-port pressure (default from the YAML)"),
        "load_pressure_bar": Port("bar", 0.0, "working-port pressure, held fixed"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "coil_current_a": Port("A", 0.0, "coil current i"),
        "ball_position_mm": Port("mm", 0.0, "ball displacement x_s (0 = supply seat, closed)"),
        "hsv_flow_lpm": Port("L/min", 0.0, "net flow out of the working port, Q_in - Q_out"),
        "supply_flow_lpm": Port("L/min", 0.0, "supply-port flow Q_in"),
        "recycle_flow_lpm": Port("L/min", 0.0, "recycle-port flow Q_out"),
        "magnetic_force_n": Port("N", 0.0, "F_mag on the armature"),
        "coil_voltage_v": Port("V", 0.0, "driver output voltage"),
        "supply_pressure_bar": Port("bar", 20.0, "supply pressure (echo)"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("hsv.yaml")

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    INPUT_ORDER = ("duty_pct", "hsv_enable", "supply_voltage_v", "supply_pressure_bar", "load_pressure_bar")  # U_*
    OUTPUT_ORDER = ("coil_current_a", "ball_position_mm", "hsv_flow_lpm", "supply_flow_lpm", "recycle_flow_lpm",
                    "magnetic_force_n", "coil_voltage_v", "supply_pressure_bar")  # Y_*
    STATE_NAMES = ("flux_wb", "ball_position_m", "ball_velocity_mps", "avg_opening", "duty_latched", "pwm_period")

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_H])

    def param_defaults(self, params: Params) -> dict[str, float]:
        return {"supply_pressure_bar": params.number("supply_pressure_bar", minimum=0.0)}
