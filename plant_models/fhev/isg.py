"""ISG of the FHEV: permanent-magnet synchronous motor of seed 000 section 3 (eq 6) with its inverter.

Machine, in the rotor (d, q) frame, amplitude-invariant Park transform (seed 000 eq 6)::

    V_d = R i_d + L_d di_d/dt - p w_m L_q i_q
    V_q = R i_q + L_q di_q/dt + p w_m (L_d i_d + Psi_m)
    M_m = 3p/2 (Psi_m i_q + (L_d - L_q) i_d i_q)
    M_m - M_load - M_f = J_m dw_m/dt            (free speed mode only; M_f = b w_m)

Inverter (averaged: the PWM/switching ripple is not modelled), torque-control mode, four stages:

1. torque limit: the request is clamped to the available torque, the smaller of the rated
   torque-speed envelope (constant torque to base speed, constant power above, fade to zero at
   the top speed) and what the DC link allows at this speed (current circle i_max and voltage
   ellipse |psi| <= (k_v u_dc/sqrt(3) - R i_max) / w_e);
2. torque reference filter, first order, time constant ``torque_filter_tau_s``: the mechanism
   that gives the paper's ~25 ms torque step response (section 3.2; see ``isg.yaml``);
3. current references: MTPA (i_d < 0 uses the reluctance torque of L_d < L_q), field weakening
   on the constant-torque curve when the MTPA point would need more than the voltage budget;
4. PI current loops, K_p = w_c L and K_i = w_i K_p (``current_loop_bandwidth_rad_s``,
   ``current_loop_integral_rad_s``), with cross-coupling and back-EMF decoupling, the voltage
   limit |u| <= u_dc/sqrt(3) by scaling the vector, and back-calculation anti-windup.

Stages 1 and 3 are the inverter's sampled reference task: :func:`post_step` runs them every
``reference_period_s`` (10 kHz, the PWM rate) of simulated time and holds the result in state
entries (``X_IDREF``, ``X_IQREF``, ``X_TAVAIL``; ``X_TNEXT`` is its next sample time). Stages 2
and 4 are continuous states integrated by ODE3 in :func:`rhs`.
``enable`` < 0.5 switches the gate drive off: :func:`post_step` zeroes currents, integrators and
reference at once (the diode freewheel, ~L i_max / u_dc = 0.3 ms, is neglected; valid while the
line back-EMF stays below u_dc, i.e. up to ``u_dc / (sqrt(3) Psi_m p)`` rad/s mechanical,
~5400 r/min at 300 V: uncontrolled generation above that is not modelled).

Units: SI inside (A, V, Wb, H, rad/s, N m, W); ports in Nm, r/min, V, A, W.
DC-side power is 3/2 (u_d i_d + u_q i_q): the inverter is ideal, as in seed 001 sec. 2.2.2.
Kernels compile with ``error_model="numpy"`` (no zero-division checks: every divisor is a
parameter that :func:`pack` keeps > 0, or guarded), ~30 % cheaper; the small helpers are
``inline="always"`` so the cached kernels do not call them out of line.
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
X_ID = 0  # d-axis current [A]
X_IQ = 1  # q-axis current [A]
X_ZD = 2  # d current PI integrator [V]
X_ZQ = 3  # q current PI integrator [V]
X_TF = 4  # filtered torque reference [N m]
X_WM = 5  # rotor speed [rad/s] (free mode: integrated; imposed mode: copy of the input)
X_IDREF = 6  # d current reference [A] (sampled by post_step)
X_IQREF = 7  # q current reference [A] (sampled by post_step)
X_TAVAIL = 8  # available torque at this speed and DC voltage [N m] (sampled by post_step)
X_TNEXT = 9  # next sample time of the reference task [s]
NX = 10

# inputs
U_TORQUE_REQ = 0  # torque request [Nm], positive = motoring
U_SPEED = 1  # imposed shaft speed [r/min]
U_ENABLE = 2  # inverter enable [0/1]
U_VDC = 3  # DC-link voltage [V]
U_LOAD = 4  # load torque on the rotor [Nm] (free mode)
NU = 5

# outputs
Y_TORQUE = 0  # air-gap torque, eq 6 [Nm]
Y_SPEED = 1  # rotor speed [r/min]
Y_ID = 2  # [A]
Y_IQ = 3  # [A]
Y_TORQUE_AVAILABLE = 4  # |torque| the ISG can give now (envelope and DC link) [Nm], >= 0
Y_ELECTRICAL_POWER = 5  # DC-side power [W], < 0 when generating
Y_VOLTAGE_MAGNITUDE = 6  # |u_dq| = peak phase voltage [V], <= u_dc / sqrt(3)
Y_SHAFT_TORQUE = 7  # air-gap torque minus friction M_f [Nm]
Y_COPPER_LOSS = 8  # 3/2 R (i_d^2 + i_q^2) [W]
Y_TORQUE_REFERENCE = 9  # the inverter's filtered, limited torque reference [Nm]
NY = 10

# packed parameters (SI)
P_POLE_PAIRS = 0
P_R = 1
P_LD = 2
P_LQ = 3
P_PSI = 4
P_J = 5
P_B = 6
P_IMAX = 7
P_KV = 8
P_KPD = 9
P_KPQ = 10
P_KID = 11
P_KIQ = 12
P_KAW = 13
P_TAU = 14
P_T_PEAK = 15
P_W_BASE = 16
P_W_FADE = 17
P_W_MAX = 18
P_FREE = 19
P_W0 = 20
P_T_I = 21  # MTPA torque at i_max [N m]
P_ID_I = 22  # MTPA d current at i_max [A]
P_IQ_I = 23  # MTPA q current at i_max [A]
P_SUBSTEP = 24
P_VDC_NOM = 25
P_INV_LD = 26  # 1 / L_d [1/H] (reciprocals: a multiply is 3x cheaper than a divide)
P_INV_LQ = 27
P_INV_TAU = 28
P_INV_J = 29
P_TS = 30  # reference task period [s]
NP = 31

MTPA_ITERATIONS = 12  # Newton steps on a convex curve: ~5 cold at 180 Nm, 1-2 warm
FW_ITERATIONS = 60  # safeguarded Newton for the field-weakening i_d: 2-3 steps warm, 60 bisections worst case
FW_TOLERANCE_A = 1e-5  # [A] last Newton step; the error left is ~1e-10 A
SQRT3 = math.sqrt(3.0)
INV_SQRT3 = 1.0 / SQRT3
RPM = math.pi / 30.0  # rad/s per r/min


def _mtpa_at_current(i: float, psi: float, a: float) -> tuple[float, float]:
    """MTPA (i_d, i_q) at current magnitude i [A]; a = L_q - L_d [H] (rationalised, a = 0 gives i_d = 0)."""
    i_d = -2.0 * a * i * i / (psi + math.sqrt(psi * psi + 8.0 * a * a * i * i))
    return i_d, math.sqrt(max(i * i - i_d * i_d, 0.0))


def pack(params: Params) -> FloatArray:
    """The packed SI parameter vector ``p``; range and consistency checks with one-line errors."""
    o = params.origin
    pp = params.number("pole_pairs", minimum=1)
    if pp != int(pp):
        raise ConfigError(f'{o}: parameter "pole_pairs" must be an integer, but got {pp}.')
    r = params.number("stator_resistance_ohm", minimum=1e-6)
    ld = params.number("d_inductance_h", minimum=1e-7)
    lq = params.number("q_inductance_h", minimum=ld)
    psi = params.number("magnet_flux_wb", minimum=1e-6)
    j = params.number("rotor_inertia_kgm2", minimum=1e-6)
    b = params.number("friction_viscous_nm_s_per_rad", minimum=0.0)
    imax = params.number("current_max_a", minimum=1e-3)
    vdc = params.number("dc_voltage_nominal_v", minimum=1.0)
    kv = params.number("voltage_margin", minimum=0.1, maximum=1.0)
    wc = params.number("current_loop_bandwidth_rad_s", minimum=1.0)
    wi = params.number("current_loop_integral_rad_s", minimum=0.0, maximum=wc / 4.0)
    kaw = params.number("antiwindup_gain_per_s", minimum=0.0)
    tau = params.number("torque_filter_tau_s", minimum=0.0)
    t_peak = params.number("peak_torque_nm", minimum=1e-3)
    n_base = params.number("base_speed_rpm", minimum=1.0)
    n_fade = params.number("fade_start_rpm", minimum=n_base)
    n_max = params.number("max_speed_rpm", minimum=n_fade + 1.0)
    n0 = params.number("initial_speed_rpm")
    h = params.number("substep_s", minimum=1e-8, maximum=1e-3)
    ts = params.number("reference_period_s", minimum=1e-7, maximum=1e-3)
    mode = params["speed_mode"]
    if mode not in ("imposed", "free"):
        raise ConfigError(f'{o}: parameter "speed_mode" must be "imposed" or "free", but got {mode!r}.')
    # ODE3's real stability interval is h |lambda| < 2.51; keep the fastest modes well inside it
    for name, rate in (("current_loop_bandwidth_rad_s", wc), ("antiwindup_gain_per_s", kaw)):
        if rate * h > 0.5:
            raise ConfigError(
                f'{o}: parameter "{name}" x substep_s must be <= 0.5 for ODE3 stability, but got {rate * h:.3g}.'
            )
    if tau < 2.0 * h:
        raise ConfigError(
            f'{o}: expected parameter "torque_filter_tau_s" >= 2 x substep_s = {2.0 * h:g}, but got {tau}.'
        )
    if imax > psi / ld:
        # beyond the characteristic current the max-torque point can leave the current circle
        # (MTPV region), which the field-weakening law here does not handle
        raise ConfigError(
            f'{o}: expected parameter "current_max_a" <= magnet_flux_wb / d_inductance_h = {psi / ld:.1f} A '
            f"(no MTPV region), but got {imax}."
        )
    id_i, iq_i = _mtpa_at_current(imax, psi, lq - ld)
    t_i = 1.5 * pp * (psi * iq_i + (ld - lq) * id_i * iq_i)
    p = np.zeros(NP)
    p[P_POLE_PAIRS] = pp
    p[P_R] = r
    p[P_LD] = ld
    p[P_LQ] = lq
    p[P_PSI] = psi
    p[P_J] = j
    p[P_B] = b
    p[P_IMAX] = imax
    p[P_KV] = kv
    p[P_KPD] = wc * ld  # closed loop s^2 + (w_c + R/L) s + w_c w_i: both poles fast (see isg.yaml)
    p[P_KPQ] = wc * lq
    p[P_KID] = wi * wc * ld
    p[P_KIQ] = wi * wc * lq
    p[P_KAW] = kaw
    p[P_TAU] = tau
    p[P_T_PEAK] = t_peak
    p[P_W_BASE] = n_base * RPM
    p[P_W_FADE] = n_fade * RPM
    p[P_W_MAX] = n_max * RPM
    p[P_FREE] = 1.0 if mode == "free" else 0.0
    p[P_W0] = n0 * RPM
    p[P_T_I] = t_i
    p[P_ID_I] = id_i
    p[P_IQ_I] = iq_i
    p[P_SUBSTEP] = h
    p[P_VDC_NOM] = vdc
    p[P_INV_LD] = 1.0 / ld
    p[P_INV_LQ] = 1.0 / lq
    p[P_INV_TAU] = 1.0 / tau
    p[P_INV_J] = 1.0 / j
    p[P_TS] = ts
    return p


@njit(cache=True, error_model="numpy")
def initial_state(p: Any) -> Any:  # pragma: no cover - compiled
    """x0: no current, no reference, rotor at ``initial_speed_rpm``, envelope at standstill."""
    x = np.zeros(NX)
    x[X_WM] = p[P_W0]
    x[X_TAVAIL] = min(p[P_T_PEAK], p[P_T_I])
    return x


@kernel(error_model="numpy", inline="always")
def envelope_torque(wm_abs: float, p: Any) -> float:  # pragma: no cover - compiled
    """Rated envelope [N m] at |w_m| [rad/s]: T_peak to base speed, T_peak w_base / w above, fade to 0 at w_max."""
    if wm_abs <= p[P_W_BASE]:
        return float(p[P_T_PEAK])
    if wm_abs <= p[P_W_FADE]:
        return float(p[P_T_PEAK] * p[P_W_BASE] / wm_abs)
    if wm_abs < p[P_W_MAX]:
        return float(p[P_T_PEAK] * p[P_W_BASE] / p[P_W_FADE] * (p[P_W_MAX] - wm_abs) / (p[P_W_MAX] - p[P_W_FADE]))
    return 0.0


@kernel(error_model="numpy", inline="always")
def flux_limit(we_abs: float, udc: float, p: Any) -> float:  # pragma: no cover - compiled
    """Steady-state flux budget [Wb] at |w_e| [rad/s]: (k_v u_dc/sqrt3 - R i_max) / w_e (>= 0)."""
    budget = p[P_KV] * max(udc, 0.0) / SQRT3 - p[P_R] * p[P_IMAX]
    if budget <= 0.0:
        return 0.0
    return float(budget / max(we_abs, 1e-9))


@kernel(error_model="numpy", inline="always")
def voltage_limited_torque(lam: float, p: Any) -> float:  # pragma: no cover - compiled
    """Largest |torque| [N m] inside the current circle i_max and the flux ellipse |psi| <= lam [Wb]."""
    if lam <= 0.0:
        return 0.0
    ld, lq, psi, imax = p[P_LD], p[P_LQ], p[P_PSI], p[P_IMAX]
    id_i, iq_i = p[P_ID_I], p[P_IQ_I]
    if (ld * id_i + psi) ** 2 + (lq * iq_i) ** 2 <= lam * lam:
        return float(p[P_T_I])  # MTPA at i_max fits: current limited
    # the circle meets the ellipse: (Ld^2 - Lq^2) i_d^2 + 2 Ld psi i_d + psi^2 + Lq^2 i_max^2 - lam^2 = 0
    qa = ld * ld - lq * lq
    qb = 2.0 * ld * psi
    qc = psi * psi + lq * lq * imax * imax - lam * lam
    if qa > -1e-15:  # L_d = L_q: linear
        i_d = -qc / qb
    else:
        disc = qb * qb - 4.0 * qa * qc
        if disc < 0.0:
            return 0.0
        i_d = (-qb + math.sqrt(disc)) / (2.0 * qa)  # the smaller root (qa < 0): left of the MTPA point
    if i_d < -imax:
        return 0.0  # even (-i_max, 0) needs more flux than the budget
    i_q = math.sqrt(max(imax * imax - i_d * i_d, 0.0))
    return float(1.5 * p[P_POLE_PAIRS] * i_q * (psi + (ld - lq) * i_d))


@kernel(error_model="numpy", inline="always")
def torque_available(wm: float, udc: float, p: Any) -> float:  # pragma: no cover - compiled
    """|torque| [N m] the ISG can give at rotor speed w_m [rad/s] and DC voltage u_dc [V]."""
    wm_abs = abs(wm)
    lam = flux_limit(p[P_POLE_PAIRS] * wm_abs, udc, p)
    return max(0.0, min(envelope_torque(wm_abs, p), voltage_limited_torque(lam, p)))


@kernel(error_model="numpy", inline="always")
def mtpa_currents(t_abs: float, p: Any, iq_guess: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """MTPA (i_d <= 0, i_q >= 0) [A] for |torque| t_abs [N m]: Newton on i_q along the MTPA curve.

    The torque along the MTPA curve is convex and increasing in i_q, so Newton converges from any
    start >= 0 (from below the first step lands above, then it decreases monotonically).
    ``iq_guess`` > 0 warm-starts it (the previous reference: 1-2 steps); else T / (3/2 p psi_m).
    """
    if t_abs <= 0.0:
        return 0.0, 0.0
    k = 1.5 * p[P_POLE_PAIRS]
    psi = p[P_PSI]
    a = p[P_LQ] - p[P_LD]
    iq = iq_guess if iq_guess > 0.0 else t_abs / (k * psi)
    for _ in range(MTPA_ITERATIONS):
        q = math.sqrt(psi * psi + 4.0 * a * a * iq * iq)
        i_d = -2.0 * a * iq * iq / (psi + q)  # MTPA: i_d = psi/2a - sqrt(psi^2/4a^2 + i_q^2)
        f = k * iq * (psi - a * i_d) - t_abs
        df = k * (psi - a * i_d) + 2.0 * k * a * a * iq * iq / q
        step = f / df
        iq -= step
        if abs(step) < 1e-5 * iq + 1e-12:  # quadratic convergence: the error left is ~1e-10 iq
            break
    q = math.sqrt(psi * psi + 4.0 * a * a * iq * iq)
    return -2.0 * a * iq * iq / (psi + q), iq


@kernel(error_model="numpy", inline="always")
def current_references(
    t_cmd: float, we: float, udc: float, p: Any, id_guess: float, iq_guess: float
) -> tuple[float, float]:  # pragma: no cover - compiled
    """(i_d*, i_q*) [A] for torque t_cmd [N m] at w_e [rad/s], u_dc [V]: MTPA, else field weakening.

    t_cmd must already be within the available torque. Field weakening moves along the
    constant-torque curve to more negative i_d until the flux meets the budget: the flux grows
    monotonically with i_d there, so a Newton step kept inside a shrinking bracket (bisection when
    it would leave it) finds it, warm-started at ``id_guess`` (the previous reference); a remainder
    outside the current circle (only at the very limit) is cut in i_q. ``iq_guess`` warm-starts MTPA.
    """
    t_abs = abs(t_cmd)
    i_d, i_q = mtpa_currents(t_abs, p, abs(iq_guess))
    ld, lq, psi, imax = p[P_LD], p[P_LQ], p[P_PSI], p[P_IMAX]
    lam2 = flux_limit(abs(we), udc, p) ** 2
    if (ld * i_d + psi) ** 2 + (lq * i_q) ** 2 > lam2:
        k = 1.5 * p[P_POLE_PAIRS]
        a = lq - ld
        lo = max(-psi / ld, -imax)
        hi = i_d
        iq_lo = t_abs / (k * (psi - a * lo))
        if (ld * lo + psi) ** 2 + (lq * iq_lo) ** 2 > lam2:
            i_d = lo  # no point of this torque fits the budget (only transiently, t_cmd > available)
        else:
            xd = id_guess if lo < id_guess < hi else 0.5 * (lo + hi)
            for _ in range(FW_ITERATIONS):
                inv_den = 1.0 / (psi - a * xd)
                iqx = t_abs * inv_den / k
                fl = ld * xd + psi
                h = fl * fl + (lq * iqx) ** 2 - lam2
                if h > 0.0:
                    hi = xd
                else:
                    lo = xd
                dh = 2.0 * ld * fl + 2.0 * lq * lq * iqx * iqx * a * inv_den
                xn = xd - h / dh if dh > 0.0 else 0.5 * (lo + hi)
                if not lo < xn < hi:
                    xn = 0.5 * (lo + hi)
                done = abs(xn - xd) < FW_TOLERANCE_A
                xd = xn
                if done:
                    break
            i_d = xd
        i_q = t_abs / (k * (psi - a * i_d))
        if i_d * i_d + i_q * i_q > imax * imax:
            i_q = math.sqrt(max(imax * imax - i_d * i_d, 0.0))
    if t_cmd < 0.0:
        i_q = -i_q
    return i_d, i_q


@kernel(error_model="numpy", inline="always")
def air_gap_torque(x: Any, p: Any) -> float:  # pragma: no cover - compiled
    """Eq 6 torque M_m = 3p/2 (psi_m i_q + (L_d - L_q) i_d i_q) [N m] of state x (for the driveline)."""
    i_d, i_q = x[X_ID], x[X_IQ]
    return float(1.5 * p[P_POLE_PAIRS] * (p[P_PSI] * i_q + (p[P_LD] - p[P_LQ]) * i_d * i_q))


@kernel(error_model="numpy", inline="always")
def rotor_speed(x: Any, u: Any, p: Any) -> float:  # pragma: no cover - compiled
    """w_m [rad/s]: the state in free mode, the imposed input otherwise."""
    if p[P_FREE] > 0.5:
        return float(x[X_WM])
    return float(u[U_SPEED] * RPM)


@kernel(error_model="numpy", inline="always")
def inverter_voltages(x: Any, u: Any, p: Any, we: float) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    """(u_d, u_q) applied and (u_d*, u_q*) before the voltage limit [V], at w_e [rad/s]."""
    i_d, i_q = x[X_ID], x[X_IQ]
    uds = p[P_KPD] * (x[X_IDREF] - i_d) + x[X_ZD] - we * p[P_LQ] * i_q  # decoupling of (6)
    uqs = p[P_KPQ] * (x[X_IQREF] - i_q) + x[X_ZQ] + we * (p[P_LD] * i_d + p[P_PSI])
    umax = max(u[U_VDC], 0.0) * INV_SQRT3  # SVPWM linear range, peak phase voltage
    mag2 = uds * uds + uqs * uqs
    if mag2 > umax * umax:
        s = umax / math.sqrt(mag2)
        return uds * s, uqs * s, uds, uqs
    return uds, uqs, uds, uqs


@kernel(error_model="numpy")
def rhs(t: float, x: Any, u: Any, p: Any, dx: Any) -> None:  # pragma: no cover - compiled
    """dx/dt in place: eq 6 electrical and mechanical parts, reference filter, current PI loops."""
    wm = rotor_speed(x, u, p)
    free = p[P_FREE] > 0.5
    for i in range(NX):
        dx[i] = 0.0
    if u[U_ENABLE] < 0.5:
        if free:
            dx[X_WM] = (-u[U_LOAD] - p[P_B] * wm) * p[P_INV_J]
        return
    we = p[P_POLE_PAIRS] * wm  # (6) w_e = p w_m
    tav = x[X_TAVAIL]
    t_cmd = min(max(u[U_TORQUE_REQ], -tav), tav)
    dx[X_TF] = (t_cmd - x[X_TF]) * p[P_INV_TAU]
    ud, uq, uds, uqs = inverter_voltages(x, u, p, we)
    i_d, i_q = x[X_ID], x[X_IQ]
    ld, lq, psi = p[P_LD], p[P_LQ], p[P_PSI]
    dx[X_ID] = (ud - p[P_R] * i_d + we * lq * i_q) * p[P_INV_LD]  # (6) d-axis voltage
    dx[X_IQ] = (uq - p[P_R] * i_q - we * (ld * i_d + psi)) * p[P_INV_LQ]  # (6) q-axis voltage
    dx[X_ZD] = p[P_KID] * (x[X_IDREF] - i_d) + p[P_KAW] * (ud - uds)  # back-calculation anti-windup
    dx[X_ZQ] = p[P_KIQ] * (x[X_IQREF] - i_q) + p[P_KAW] * (uq - uqs)
    if free:
        torque = air_gap_torque(x, p)  # (6) torque
        dx[X_WM] = (torque - u[U_LOAD] - p[P_B] * wm) * p[P_INV_J]  # (6) M_m - M_load - M_f = J dw/dt


@kernel(error_model="numpy")
def post_step(t: float, x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    """After each substep ending at t [s]: the enable, and when due the inverter's reference task.

    The reference task (torque limit, available torque, MTPA / field-weakening references) runs
    every ``reference_period_s`` of simulated time, at the first substep end at or after its
    sample time ``X_TNEXT``; a jump of t backwards (a new run) or forwards resynchronises it.
    """
    wm = rotor_speed(x, u, p)
    x[X_WM] = wm
    enabled = u[U_ENABLE] >= 0.5
    if not enabled:
        x[X_ID] = 0.0
        x[X_IQ] = 0.0
        x[X_ZD] = 0.0
        x[X_ZQ] = 0.0
        x[X_TF] = 0.0
        x[X_IDREF] = 0.0
        x[X_IQREF] = 0.0
    ts = p[P_TS]
    tn = x[X_TNEXT]
    if tn - 2.0 * ts <= t < tn - 1e-9:
        return  # not due
    tn += ts
    if tn <= t + 1e-9 or tn > t + ts + 1e-9:
        tn = t + ts
    x[X_TNEXT] = tn
    udc = u[U_VDC]
    tav = torque_available(wm, udc, p)
    x[X_TAVAIL] = tav
    if not enabled:
        return
    tf = min(max(x[X_TF], -tav), tav)
    x[X_TF] = tf
    i_d, i_q = current_references(tf, p[P_POLE_PAIRS] * wm, udc, p, x[X_IDREF], x[X_IQREF])
    x[X_IDREF] = i_d
    x[X_IQREF] = i_q


@kernel(error_model="numpy")
def outputs(t: float, x: Any, u: Any, p: Any, y: Any) -> None:  # pragma: no cover - compiled
    """Outputs in place (see ``Y_*``)."""
    wm = rotor_speed(x, u, p)
    i_d, i_q = x[X_ID], x[X_IQ]
    torque = air_gap_torque(x, p)  # (6)
    ud = 0.0
    uq = 0.0
    if u[U_ENABLE] >= 0.5:
        ud, uq, _, _ = inverter_voltages(x, u, p, p[P_POLE_PAIRS] * wm)
    y[Y_TORQUE] = torque
    y[Y_SPEED] = wm / RPM
    y[Y_ID] = i_d
    y[Y_IQ] = i_q
    y[Y_TORQUE_AVAILABLE] = x[X_TAVAIL]
    y[Y_ELECTRICAL_POWER] = 1.5 * (ud * i_d + uq * i_q)
    y[Y_VOLTAGE_MAGNITUDE] = math.sqrt(ud * ud + uq * uq)
    y[Y_SHAFT_TORQUE] = torque - p[P_B] * wm
    y[Y_COPPER_LOSS] = 1.5 * p[P_R] * (i_d * i_d + i_q * i_q)
    y[Y_TORQUE_REFERENCE] = x[X_TF]


@kernel(error_model="numpy")
def advance(t: float, x: Any, u: Any, p: Any, h: float, n: int, w: Any) -> float:  # pragma: no cover - compiled
    """n substeps of h [s]: one ODE3 step of :func:`rhs`, then :func:`post_step`; returns the end time.

    ``w`` is a :func:`plant_models.integrators.workspace` ``(5, NX)``; the substeps are
    :data:`plant_models.integrators.ode3_substeps` (the ODE3 of ``ode3_advance``, inlined).
    """
    return ode3_substeps(rhs, post_step, t, x, u, p, h, n, w)


INPUT_INDEX = {
    "torque_request_nm": U_TORQUE_REQ,
    "speed_rpm": U_SPEED,
    "enable": U_ENABLE,
    "dc_voltage_v": U_VDC,
    "load_torque_nm": U_LOAD,
}
OUTPUT_INDEX = {
    "torque_nm": Y_TORQUE,
    "speed_rpm": Y_SPEED,
    "id_a": Y_ID,
    "iq_a": Y_IQ,
    "torque_available_nm": Y_TORQUE_AVAILABLE,
    "electrical_power_w": Y_ELECTRICAL_POWER,
    "voltage_magnitude_v": Y_VOLTAGE_MAGNITUDE,
    "shaft_torque_nm": Y_SHAFT_TORQUE,
    "copper_loss_w": Y_COPPER_LOSS,
    "torque_reference_nm": Y_TORQUE_REFERENCE,
}
STATE_NAMES = (
    "i_d", "i_q", "z_d", "z_q", "torque_filter", "omega_m", "i_d_ref", "i_q_ref", "torque_available", "t_next_sample",
)


class ISG(CompiledModel):
    """ISG PMSM (seed 000 eq 6) and its torque-controlled inverter, stepped by :func:`advance`.

    ``dc_voltage_v`` starts at the YAML's ``dc_voltage_nominal_v``. In ``speed_mode: imposed`` the
    rotor turns at ``speed_rpm``; in ``free`` it integrates eq 6's mechanical part with
    ``rotor_inertia_kgm2`` against ``load_torque_nm`` and the viscous friction.
    """

    INPUTS: ClassVar[dict[str, Port]] = {
        "torque_request_nm": Port("Nm", 0.0, "target torque T_m_tar from the VCU, positive = motoring"),
        "speed_rpm": Port("r/min", 0.0, "shaft speed imposed by the driveline (speed_mode imposed)"),
        "enable": Port("-", 1.0, "inverter enable: 0 gives zero current and torque"),
        "dc_voltage_v": Port("V", 0.0, "DC-link voltage; set to dc_voltage_nominal_v at construction"),
        "load_torque_nm": Port("Nm", 0.0, "load torque on the rotor (speed_mode free)"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "torque_nm": Port("Nm", 0.0, "air-gap torque M_m of eq 6"),
        "speed_rpm": Port("r/min", 0.0, "rotor speed"),
        "id_a": Port("A", 0.0, "d-axis current"),
        "iq_a": Port("A", 0.0, "q-axis current"),
        "torque_available_nm": Port("Nm", 0.0, "torque the ISG can give at this speed and DC voltage (>= 0, either sign)"),
        "electrical_power_w": Port("W", 0.0, "DC-side power, negative when generating"),
        "voltage_magnitude_v": Port("V", 0.0, "|u_dq|, the peak phase voltage, <= u_dc/sqrt(3)"),
        "shaft_torque_nm": Port("Nm", 0.0, "air-gap torque minus viscous friction M_f"),
        "copper_loss_w": Port("W", 0.0, "stator copper loss 3/2 R |i|^2"),
        "torque_reference_nm": Port("Nm", 0.0, "the inverter's limited, filtered torque reference"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("isg.yaml")

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    POST_STEP_ON_RESET = True
    INPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(INPUT_INDEX)
    OUTPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(OUTPUT_INDEX)
    STATE_NAMES: ClassVar[tuple[str, ...]] = STATE_NAMES

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_SUBSTEP])

    def param_defaults(self, params: Params) -> dict[str, float]:
        return {"dc_voltage_v": float(self.p[P_VDC_NOM])}
