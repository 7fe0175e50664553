"""Wet multi-plate main clutch and driveline of the FHEV: seed 000 eqs 14-15, seed 001 eqs 87-100.

Topology (seed 000 Fig. 1 / Fig. 9)::

    engine (I_e, w_e) -- main clutch T_c -- ISG + DCT input (I_m, w_m) -- DCT i_DCT, eta_t
        -- final drive i_a -- wheels + vehicle (I_w = J_wheels + m r_w^2, w_w) -- road loads T_L

Sign convention: ``T_c`` is the torque the clutch transmits from the engine side to the ISG side,
``T_c > 0`` when the engine drives (slip ``w_e - w_m > 0``). Seed 000 writes eq 14 with the
magnitude ``T_c0`` of the cranking case (``T_m - T_c0``); with the signed ``T_c`` it reads::

    slipping (14):  I_e dw_e = T_e - T_c
                    T_s = T_m + T_c - I_m dw_m              (DCT input shaft torque)
                    T_w = T_s i eta_e,  T_w - T_L = I_w dw_w,  w_m = i w_w,  i = i_DCT i_a
                    =>  (I_m + I_w / (i^2 eta_e)) dw_m = T_m + T_c - T_L / (i eta_e)
    locked (15):    w_e = w_m,  (I_e + I_m + I_w / (i^2 eta_e)) dw_m = T_e + T_m - T_L / (i eta_e)
    neutral:        I_m dw_m = T_m + T_c (or T_e + T_m locked),  I_w dw_w = -T_L

``eta_e = eta_t`` when power flows to the wheels and ``1/eta_t`` when it flows back
(seed 001 eq 84, with the sign of the power ``T_s w_m``); the sign of ``T_s`` does not depend on
``eta_e`` (``T_s ~ T_in I_w + I_in i T_L``), so there is no implicit loop.

Clutch (seed 000 section 4; seed 001 eqs 87-93): ``F_n`` is ``clutch_force_n`` (the hydraulics
model gives it >= 0 once the free travel is taken up); ``r_m = 2/3 (r_o^3 - r_i^3)/(r_o^2 - r_i^2)``;
slipping ``T_c = mu_d n_f r_m F_n dir`` (eq 91); static capacity ``T_cs = mu_s n_f r_m F_n``.
The torque the locked clutch must carry is eq 93 generalised:
``T_req = T_e - I_e dw`` with ``dw`` from the locked equation (15).

Discrete logic, all in :func:`post_step` after each substep (the kernel itself is smooth):

- ``dir`` (state ``X_SLIP_DIR``, +-1) is the friction direction while slipping. It is held over a
  substep, so ``rhs`` has no discontinuity inside a step; a slip zero-crossing is detected at the
  end of the substep (``slip * dir <= 0``); the slip overshoots zero by at most one substep's
  change (~0.07 rad/s here), which the momentum-conserving merge then removes.
- lock when ``T_cs > 0`` and ``|T_req| <= T_cs`` and (the slip crossed zero, or ``|slip| <
  lock_slip_radps`` while still falling). Locking merges the two speeds conserving the momentum
  ``I_e w_e + J_2 w_m`` (``J_2 = I_m + I_w/i^2``; a plastic impact); the kinetic energy it
  removes is added to the clutch dissipation ``X_E_CLUTCH``.
- unlock when ``|T_req| > T_cs``; ``dir = sgn(T_req)``. Since ``mu_s > mu_d`` the clutch only
  re-locks once the needed torque falls below the dynamic torque: the hysteresis is physical. Even
  with ``mu_s = mu_d`` a re-lock needs the slip to come back through zero, so neither decision can
  repeat on the next substep (no chatter).
- gear (input, 0 = neutral, 1..n) engages at the next ``post_step`` (``advance`` runs one before
  its first substep, so at once in ``Driveline.step``; after one substep in a composite): an instantaneous
  synchronisation conserving ``I_w w_w + i I_in w_m`` (``I_in = I_m``, plus ``I_e`` when locked);
  the kinetic energy lost goes to ``X_E_DRIVELINE``. An unknown gear number is neutral.
- engine end stop: while slipping, the crankshaft is not driven backwards (``engine_no_reverse``);
  locked to a driveline that rolls backwards, it turns backwards with it.
- projections ``w_w = w_m / i`` in gear and ``w_e = w_m`` when locked remove rounding drift.

Road loads (seed 001 eqs 94-99): ``F = F_a + F_r + F_g + F_b``, ``T_L = r_w F``; the sign of the
rolling resistance and of the brake ramps linearly below ``standstill_speed_radps`` (seed 002
eqs 17-18), so a braked vehicle at rest is held (it creeps at most ``w_min T_hold / T_b``).
Tyre slip is not modelled (``v = w_w r_w``). The brake force is capped at ``m g`` (eq 98).

Jerk: the vehicle acceleration ``a = r_w dw_w`` through a second-order low-pass
``w_j^2 / (s^2 + 2 zeta w_j s + w_j^2)`` (``jerk_filter_hz``, Butterworth damping); the jerk output
is the derivative of the filtered acceleration (a filter state), i.e. ``s w_j^2/(...)`` applied to
``a``. The velocity jump of a gear synchronisation is not seen by it (an impulse).

Cost (measured, 2-core shared box): ``rhs`` ~0.13 us, ``post_step`` ~0.14 us, one ODE3 substep
with its ``post_step`` in :func:`advance` ~0.55 us; ``Driveline.step`` of 1 ms (10 substeps) ~10 us.

Energy bookkeeping states (J): engine work ``int T_e w_e``, ISG work ``int T_m w_m``, clutch
dissipation ``int T_c (w_e - w_m)`` (+ locking impacts), driveline losses (``eta_t`` and gear
synchronisation) and the work against road loads, grade and brakes ``int T_L w_w``, so that
``W_engine + W_isg = dKE + E_clutch + E_driveline + E_road`` at any time.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numba import njit

from plant_models.compiled import CompiledModel, Kernels
from plant_models.integrators import FloatArray, kernel, ode3_substeps
from rig.errors import ConfigError
from rig.model import Params, Port

RPM = 60.0 / (2.0 * math.pi)  # r/min per rad/s

# inputs
U_ENGINE_TORQUE_NM = 0  # engine effective (or drag) torque on the crankshaft [Nm]
U_ISG_TORQUE_NM = 1  # ISG air-gap torque on the ISG shaft [Nm]
U_CLUTCH_FORCE_N = 2  # piston normal force on the plate pack [N], >= 0
U_GEAR = 3  # DCT gear, 0 neutral, 1..n
U_BRAKE_TORQUE_NM = 4  # friction brake torque at the wheels [Nm], >= 0
U_GRADE_PCT = 5  # road grade [%], > 0 uphill
NU = 6

# states
X_ENGINE_SPEED = 0  # w_e [rad/s]
X_ISG_SPEED = 1  # w_m [rad/s] (DCT input shaft)
X_WHEEL_SPEED = 2  # w_w [rad/s] (= w_m / i in gear; free in neutral)
X_LOCKED = 3  # clutch lock flag 0/1
X_SLIP_DIR = 4  # friction direction while slipping, +-1
X_GEAR = 5  # engaged gear 0..n
X_ACC_FILT = 6  # low-passed vehicle acceleration [m/s^2]
X_JERK = 7  # its derivative: the jerk output [m/s^3]
X_POSITION = 8  # distance travelled [m]
X_W_ENGINE = 9  # int T_e w_e dt [J]
X_W_ISG = 10  # int T_m w_m dt [J]
X_E_CLUTCH = 11  # clutch dissipation [J]
X_E_DRIVELINE = 12  # DCT/final-drive losses and gear synchronisation [J]
X_E_ROAD = 13  # work against road loads, grade and brakes [J]
X_LOCK_EVENTS = 14  # number of clutch lockings (diagnostics)
X_UNLOCK_EVENTS = 15  # number of clutch unlockings (diagnostics)
NX = 16

# outputs
Y_ENGINE_SPEED_RPM = 0
Y_ISG_SPEED_RPM = 1
Y_WHEEL_SPEED_RPM = 2
Y_VEHICLE_SPEED_KMH = 3
Y_CLUTCH_TORQUE_NM = 4
Y_CLUTCH_CAPACITY_NM = 5
Y_SLIP_RPM = 6
Y_CLUTCH_LOCKED = 7
Y_ACCELERATION_MPS2 = 8
Y_JERK_MPS3 = 9
Y_WHEEL_TORQUE_NM = 10
Y_ROAD_LOAD_N = 11
NY = 12

# packed parameters (SI)
P_IE = 0  # engine inertia [kg m^2]
P_IM = 1  # ISG + DCT input inertia [kg m^2]
P_IW = 2  # total inertia at the wheels, J_wheels + m r_w^2 [kg m^2]
P_MASS = 3  # [kg]
P_RW = 4  # wheel radius [m]
P_CD = 5  # drag coefficient [-]
P_AF = 6  # frontal area [m^2]
P_RHO = 7  # air density [kg/m^3]
P_CR0 = 8  # rolling coefficient [-]
P_CR1 = 9  # rolling coefficient [s^2/m^2]
P_G = 10  # [m/s^2]
P_WMIN = 11  # standstill ramp speed at the wheel [rad/s]
P_IA = 12  # final drive ratio [-]
P_ETA = 13  # transmission efficiency [-]
P_KD = 14  # mu_d n_f r_m: slipping torque per newton [Nm/N]
P_KS = 15  # mu_s n_f r_m: static capacity per newton [Nm/N]
P_RM = 16  # mean friction radius [m]
P_LOCK_SLIP = 17  # lock slip threshold [rad/s]
P_NO_REVERSE = 18  # engine end stop while slipping 0/1
P_JERK_W = 19  # jerk filter cut-off [rad/s]
P_JERK_ZETA = 20  # jerk filter damping [-]
P_LOSSES = 21  # losses switch 0/1
P_SUBSTEP = 22  # [s]
P_V0 = 23  # initial vehicle speed [m/s]
P_GEAR0 = 24  # initial gear
P_WE0 = 25  # initial engine speed [rad/s]
P_WM0 = 26  # initial ISG speed in neutral [rad/s]
P_LOCK0 = 27  # initial lock flag
P_NGEARS = 28  # number of forward gears n
P_RATIO = 29  # i_DCT of gear 1 at P_RATIO, ..., gear n at P_RATIO + n - 1
MAX_GEARS = 10


def pack(params: Params) -> FloatArray:
    """The packed SI parameter vector ``p`` (module constants ``P_*``), range-checked."""
    n = params.number
    ie = n("engine_inertia_kgm2", minimum=1e-4)
    im = n("isg_inertia_kgm2", minimum=1e-4)
    jw = n("wheel_rot_inertia_kgm2", minimum=0.0)
    m = n("vehicle_mass_kg", minimum=1.0)
    rw = n("wheel_radius_m", minimum=0.05, maximum=2.0)
    ro = n("clutch_outer_radius_m", minimum=1e-3, maximum=1.0)
    ri = n("clutch_inner_radius_m", minimum=0.0, maximum=ro)
    if ri >= ro:
        raise ConfigError(
            f'{params.origin}: expected parameter "clutch_inner_radius_m" less than '
            f"clutch_outer_radius_m ({ro}), but got {ri}."
        )
    nf = n("clutch_friction_surfaces", minimum=1.0, maximum=40.0)
    if nf != round(nf):
        raise ConfigError(f'{params.origin}: parameter "clutch_friction_surfaces" must be a whole number, but got {nf}.')
    mu_d = n("mu_dynamic", minimum=0.0, maximum=1.0)
    mu_s = n("mu_static", minimum=mu_d, maximum=1.0)
    ratios = params.vector("dct_ratios")
    if not 1 <= len(ratios) <= MAX_GEARS:
        raise ConfigError(
            f'{params.origin}: parameter "dct_ratios" must have 1 to {MAX_GEARS} gears, but got {len(ratios)}.'
        )
    for k, r in enumerate(ratios):
        if r <= 0.0:
            raise ConfigError(
                f'{params.origin}: expected parameter "dct_ratios" gear {k + 1} greater than 0, but got {r}.'
            )
    flags = {}
    for key in ("losses_enabled", "engine_no_reverse", "initial_clutch_locked"):
        v = params[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or v not in (0, 1):
            raise ConfigError(f'{params.origin}: parameter "{key}" must be 0 or 1, but got {v!r}.')
        flags[key] = float(v)
    gear0 = n("initial_gear", minimum=0.0, maximum=float(len(ratios)))
    if gear0 != round(gear0):
        raise ConfigError(f'{params.origin}: parameter "initial_gear" must be a whole number, but got {gear0}.')
    rm = 2.0 / 3.0 * (ro**3 - ri**3) / (ro**2 - ri**2)
    p = np.zeros(P_RATIO + len(ratios))
    p[P_IE] = ie
    p[P_IM] = im
    p[P_IW] = jw + m * rw * rw  # seed 001 eq 100
    p[P_MASS] = m
    p[P_RW] = rw
    p[P_CD] = n("drag_coefficient", minimum=0.0, maximum=2.0)
    p[P_AF] = n("frontal_area_m2", minimum=0.0, maximum=20.0)
    p[P_RHO] = n("air_density_kgm3", minimum=0.0, maximum=2.0)
    p[P_CR0] = n("rolling_coeff_0", minimum=0.0, maximum=0.1)
    p[P_CR1] = n("rolling_coeff_1", minimum=0.0, maximum=1e-3)
    p[P_G] = n("gravity_mps2", minimum=0.0, maximum=20.0)
    p[P_WMIN] = n("standstill_speed_radps", minimum=1e-4, maximum=10.0)
    p[P_IA] = n("final_drive_ratio", minimum=0.1, maximum=50.0)
    p[P_ETA] = n("transmission_efficiency", minimum=0.5, maximum=1.0)
    p[P_KD] = mu_d * nf * rm
    p[P_KS] = mu_s * nf * rm
    p[P_RM] = rm
    p[P_LOCK_SLIP] = n("lock_slip_radps", minimum=0.0, maximum=10.0)
    p[P_NO_REVERSE] = flags["engine_no_reverse"]
    h = n("substep_s", minimum=1e-7, maximum=1e-2)
    fj = n("jerk_filter_hz", minimum=0.1, maximum=0.1 / h)
    p[P_JERK_W] = 2.0 * math.pi * fj
    p[P_JERK_ZETA] = n("jerk_filter_damping", minimum=0.1, maximum=2.0)
    p[P_LOSSES] = flags["losses_enabled"]
    p[P_SUBSTEP] = h
    p[P_V0] = n("initial_vehicle_speed_kmh", minimum=-100.0, maximum=300.0) / 3.6
    p[P_GEAR0] = gear0
    p[P_WE0] = n("initial_engine_speed_rpm", minimum=0.0, maximum=10000.0) / RPM
    p[P_WM0] = n("initial_isg_speed_rpm", minimum=-20000.0, maximum=20000.0) / RPM
    p[P_LOCK0] = flags["initial_clutch_locked"]
    p[P_NGEARS] = len(ratios)
    p[P_RATIO : P_RATIO + len(ratios)] = ratios
    return p


@kernel
def overall_ratio(p: Any, gear: int) -> float:  # pragma: no cover - compiled
    """i_DCT i_a of an engaged gear; 0 in neutral or for an unknown gear."""
    if gear < 1 or gear > int(p[P_NGEARS]):
        return 0.0
    return float(p[P_RATIO + gear - 1] * p[P_IA])


@kernel
def road_load(ww: float, u: Any, p: Any) -> tuple[float, float]:  # pragma: no cover - compiled
    """(T_L [Nm at the wheels], F [N]) of seed 001 eqs 94-99 at wheel speed ww [rad/s]."""
    rw = p[P_RW]
    mg = p[P_MASS] * p[P_G]
    v = ww * rw
    tan_a = 0.01 * u[U_GRADE_PCT]
    cos_a = 1.0 / math.sqrt(1.0 + tan_a * tan_a)  # alpha = atan(grade / 100)
    s = ww / p[P_WMIN]  # sgn(v) with the standstill ramp of seed 002 eqs 17-18
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    loss = p[P_LOSSES]
    fa = loss * 0.5 * p[P_RHO] * p[P_CD] * p[P_AF] * v * abs(v)  # (95)
    fr = loss * cos_a * mg * (p[P_CR0] + p[P_CR1] * v * v) * s  # (96)
    fg = tan_a * cos_a * mg  # (97) sin(alpha) m g
    tb = min(max(u[U_BRAKE_TORQUE_NM], 0.0), mg * rw) * s  # (98), as a wheel torque
    tl = rw * (fa + fr + fg) + tb  # (94), (99)
    return tl, tl / rw


@kernel
def dynamics(
    we: float, wm: float, ww: float, locked: bool, direction: float, gear: int, u: Any, p: Any
) -> tuple[float, float, float, float, float, float, float, float, float]:  # pragma: no cover - compiled
    """Eqs 14/15 at one state: (dw_e, dw_m, dw_w, T_c, T_s, T_w, T_L, F_road, eta_e).

    Speeds rad/s, torques Nm; ``T_c`` transmitted (the required torque when locked), ``T_s`` DCT
    input shaft torque, ``T_w`` wheel torque, ``F_road`` eq 94 [N], ``eta_e`` the efficiency used.
    """
    ie = p[P_IE]
    im = p[P_IM]
    iw = p[P_IW]
    te = u[U_ENGINE_TORQUE_NM]
    tm = u[U_ISG_TORQUE_NM]
    i = overall_ratio(p, gear)
    if i > 0.0:
        ww = wm / i
    tl, f = road_load(ww, u, p)
    if locked:
        t_in = te + tm  # (15)
        i_in = ie + im
        tc = 0.0
    else:
        tc = p[P_KD] * max(u[U_CLUTCH_FORCE_N], 0.0) * direction  # (91)
        t_in = tm + tc  # (14)
        i_in = im
    eta = 1.0
    if i > 0.0:
        if p[P_LOSSES] > 0.5:
            eta = p[P_ETA]
            if (t_in * iw + i_in * i * tl) * wm < 0.0:  # sgn(T_s w_m): power flows back (seed 001 eq 84)
                eta = 1.0 / eta
        dwm = (t_in - tl / (i * eta)) / (i_in + iw / (i * i * eta))
        ts = t_in - i_in * dwm
        tw = ts * i * eta
        dww = dwm / i
    else:
        dwm = t_in / i_in
        ts = 0.0
        tw = 0.0
        dww = -tl / iw
    if locked:
        dwe = dwm
        tc = te - ie * dwm  # (93): torque the locked clutch carries
    else:
        dwe = (te - tc) / ie  # (14) / (87)
        if p[P_NO_REVERSE] > 0.5 and we <= 0.0 and dwe < 0.0:
            dwe = 0.0  # crankshaft end stop
    return dwe, dwm, dww, tc, ts, tw, tl, f, eta


@kernel
def rhs(t: float, x: Any, u: Any, p: Any, dx: Any) -> None:  # pragma: no cover - compiled
    """dx/dt in place; t [s], x states ``X_*``, u inputs ``U_*``, p from :func:`pack`."""
    we = x[X_ENGINE_SPEED]
    wm = x[X_ISG_SPEED]
    ww = x[X_WHEEL_SPEED]
    locked = x[X_LOCKED] > 0.5
    gear = int(x[X_GEAR] + 0.5)
    dwe, dwm, dww, tc, ts, tw, tl, _f, _eta = dynamics(we, wm, ww, locked, x[X_SLIP_DIR], gear, u, p)
    dx[X_ENGINE_SPEED] = dwe
    dx[X_ISG_SPEED] = dwm
    dx[X_WHEEL_SPEED] = dww
    dx[X_LOCKED] = 0.0
    dx[X_SLIP_DIR] = 0.0
    dx[X_GEAR] = 0.0
    wj = p[P_JERK_W]
    acc = p[P_RW] * dww
    dx[X_ACC_FILT] = x[X_JERK]
    dx[X_JERK] = wj * wj * (acc - x[X_ACC_FILT]) - 2.0 * p[P_JERK_ZETA] * wj * x[X_JERK]
    i = overall_ratio(p, gear)
    if i > 0.0:
        ww = wm / i
    dx[X_POSITION] = p[P_RW] * ww
    dx[X_W_ENGINE] = u[U_ENGINE_TORQUE_NM] * we
    dx[X_W_ISG] = u[U_ISG_TORQUE_NM] * wm
    dx[X_E_CLUTCH] = 0.0 if locked else tc * (we - wm)
    dx[X_E_DRIVELINE] = ts * wm - tw * ww
    dx[X_E_ROAD] = tl * ww
    dx[X_LOCK_EVENTS] = 0.0
    dx[X_UNLOCK_EVENTS] = 0.0


@kernel
def kinetic_energy(x: Any, p: Any) -> float:  # pragma: no cover - compiled
    """Kinetic energy of engine, ISG side and vehicle [J]."""
    return float(
        0.5 * p[P_IE] * x[X_ENGINE_SPEED] ** 2
        + 0.5 * p[P_IM] * x[X_ISG_SPEED] ** 2
        + 0.5 * p[P_IW] * x[X_WHEEL_SPEED] ** 2
    )


@kernel
def required_clutch_torque(x: Any, u: Any, p: Any) -> float:  # pragma: no cover - compiled
    """T_req [Nm]: the torque the clutch would carry locked at the ISG speed (eq 93 generalised)."""
    return dynamics(
        x[X_ISG_SPEED], x[X_ISG_SPEED], x[X_WHEEL_SPEED], True, 1.0, int(x[X_GEAR] + 0.5), u, p
    )[3]


@kernel
def post_step(t: float, x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    """After each substep: gear engagement, projections, engine end stop, clutch lock/unlock."""
    ie = p[P_IE]
    im = p[P_IM]
    iw = p[P_IW]
    locked = x[X_LOCKED] > 0.5
    # gear input -> engaged gear (instantaneous synchronisation conserving momentum)
    g_in = u[U_GEAR]
    gear = 0
    if g_in == g_in and -0.5 < g_in < p[P_NGEARS] + 0.5:  # NaN or unknown -> neutral
        gear = int(g_in + 0.5)
    if gear != int(x[X_GEAR] + 0.5):
        i = overall_ratio(p, gear)
        if i > 0.0:
            ke0 = kinetic_energy(x, p)
            i_in = im + ie if locked else im
            wwn = (iw * x[X_WHEEL_SPEED] + i * i_in * x[X_ISG_SPEED]) / (iw + i * i * i_in)
            x[X_WHEEL_SPEED] = wwn
            x[X_ISG_SPEED] = i * wwn
            if locked:
                x[X_ENGINE_SPEED] = i * wwn
            x[X_E_DRIVELINE] += ke0 - kinetic_energy(x, p)
        x[X_GEAR] = float(gear)
    i = overall_ratio(p, gear)
    # projections onto the constraints (rounding drift only)
    if i > 0.0:
        x[X_WHEEL_SPEED] = x[X_ISG_SPEED] / i
    if locked:
        x[X_ENGINE_SPEED] = x[X_ISG_SPEED]
    elif p[P_NO_REVERSE] > 0.5 and x[X_ENGINE_SPEED] < 0.0:
        x[X_ENGINE_SPEED] = 0.0
    # clutch lock / unlock (seed 001 eqs 91-93)
    fn = max(u[U_CLUTCH_FORCE_N], 0.0)
    tcs = p[P_KS] * fn
    tcd = p[P_KD] * fn
    treq = required_clutch_torque(x, u, p)
    if locked:
        if abs(treq) > tcs:
            x[X_LOCKED] = 0.0
            x[X_SLIP_DIR] = 1.0 if treq > 0.0 else -1.0
            x[X_UNLOCK_EVENTS] += 1.0
        return
    we = x[X_ENGINE_SPEED]
    wm = x[X_ISG_SPEED]
    slip = we - wm
    d = x[X_SLIP_DIR]
    crossed = slip * d <= 0.0
    approaching = abs(slip) < p[P_LOCK_SLIP] and (treq - tcd * d) * d < 0.0
    if tcs > 0.0 and abs(treq) <= tcs and (crossed or approaching):
        j2 = im + iw / (i * i) if i > 0.0 else im
        w = (ie * we + j2 * wm) / (ie + j2)  # momentum conserved (plastic impact)
        ke0 = kinetic_energy(x, p)
        x[X_ENGINE_SPEED] = w
        x[X_ISG_SPEED] = w
        if i > 0.0:
            x[X_WHEEL_SPEED] = w / i
        x[X_E_CLUTCH] += ke0 - kinetic_energy(x, p)
        x[X_LOCKED] = 1.0
        x[X_LOCK_EVENTS] += 1.0
    elif slip != 0.0 and crossed:
        x[X_SLIP_DIR] = 1.0 if slip > 0.0 else -1.0
    elif slip == 0.0 and treq != 0.0:
        x[X_SLIP_DIR] = 1.0 if treq > 0.0 else -1.0


@kernel
def outputs(t: float, x: Any, u: Any, p: Any, y: Any) -> None:  # pragma: no cover - compiled
    """Outputs ``Y_*`` in place (units in their names)."""
    locked = x[X_LOCKED] > 0.5
    gear = int(x[X_GEAR] + 0.5)
    _dwe, _dwm, dww, tc, _ts, tw, _tl, f, _eta = dynamics(
        x[X_ENGINE_SPEED], x[X_ISG_SPEED], x[X_WHEEL_SPEED], locked, x[X_SLIP_DIR], gear, u, p
    )
    y[Y_ENGINE_SPEED_RPM] = x[X_ENGINE_SPEED] * RPM
    y[Y_ISG_SPEED_RPM] = x[X_ISG_SPEED] * RPM
    y[Y_WHEEL_SPEED_RPM] = x[X_WHEEL_SPEED] * RPM
    y[Y_VEHICLE_SPEED_KMH] = x[X_WHEEL_SPEED] * p[P_RW] * 3.6
    y[Y_CLUTCH_TORQUE_NM] = tc
    y[Y_CLUTCH_CAPACITY_NM] = p[P_KS] * max(u[U_CLUTCH_FORCE_N], 0.0)
    y[Y_SLIP_RPM] = (x[X_ENGINE_SPEED] - x[X_ISG_SPEED]) * RPM
    y[Y_CLUTCH_LOCKED] = 1.0 if locked else 0.0
    y[Y_ACCELERATION_MPS2] = p[P_RW] * dww
    y[Y_JERK_MPS3] = x[X_JERK]
    y[Y_WHEEL_TORQUE_NM] = tw
    y[Y_ROAD_LOAD_N] = f


@njit(cache=True)
def initial_state(p: Any) -> Any:  # pragma: no cover - compiled
    """x0 from the ``initial_*`` parameters, inputs at zero (jerk filter at its steady state)."""
    x = np.zeros(NX)
    gear = int(p[P_GEAR0] + 0.5)
    i = overall_ratio(p, gear)
    ww = p[P_V0] / p[P_RW]
    wm = i * ww if i > 0.0 else p[P_WM0]
    locked = p[P_LOCK0] > 0.5
    we = wm if locked else p[P_WE0]
    x[X_ENGINE_SPEED] = we
    x[X_ISG_SPEED] = wm
    x[X_WHEEL_SPEED] = ww
    x[X_LOCKED] = 1.0 if locked else 0.0
    x[X_SLIP_DIR] = -1.0 if we < wm else 1.0
    x[X_GEAR] = float(gear)
    u = np.zeros(NU)
    u[U_GEAR] = float(gear)
    x[X_ACC_FILT] = p[P_RW] * dynamics(we, wm, ww, locked, x[X_SLIP_DIR], gear, u, p)[2]
    return x


@kernel
def advance(t: float, x: Any, u: Any, p: Any, h: float, n: int, w: Any) -> float:  # pragma: no cover - compiled
    """``post_step`` (applies input-driven switches at once), then n x (ODE3 substep + post_step).

    ``w`` is a :func:`plant_models.integrators.workspace` ``(5, NX)``; the substeps are
    :data:`plant_models.integrators.ode3_substeps` (the ODE3 of ``ode3_advance``, inlined).
    """
    post_step(t, x, u, p)
    return ode3_substeps(rhs, post_step, t, x, u, p, h, n, w)


STATE_NAMES = (
    "engine_speed_radps", "isg_speed_radps", "wheel_speed_radps", "clutch_locked", "slip_dir", "gear",
    "acc_filt_mps2", "jerk_mps3", "position_m", "engine_work_j", "isg_work_j", "clutch_loss_j",
    "driveline_loss_j", "road_work_j", "lock_events", "unlock_events",
)


class Driveline(CompiledModel):
    """Main clutch + DCT + vehicle (seed 000 eqs 14-15); see the module docstring."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "engine_torque_nm": Port("Nm", 0.0, "engine effective torque (drag torque before ignition) on the crankshaft"),
        "isg_torque_nm": Port("Nm", 0.0, "ISG torque on the ISG / DCT input shaft"),
        "clutch_force_n": Port("N", 0.0, "main clutch piston normal force on the plates (>= 0; negative = 0)"),
        "gear": Port("-", 0.0, "DCT gear: 0 neutral, 1..7 (an unknown number is neutral)"),
        "brake_torque_nm": Port("Nm", 0.0, "friction brake torque at the wheels, >= 0"),
        "grade_pct": Port("%", 0.0, "road grade, > 0 uphill"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "engine_speed_rpm": Port("r/min", 0.0, "engine (clutch driving side) speed"),
        "isg_speed_rpm": Port("r/min", 0.0, "ISG = clutch driven side = DCT input speed"),
        "wheel_speed_rpm": Port("r/min", 0.0, "wheel speed"),
        "vehicle_speed_kmh": Port("km/h", 0.0, "vehicle speed (no tyre slip)"),
        "clutch_torque_nm": Port("Nm", 0.0, "torque transmitted engine -> ISG side (signed; carried torque when locked)"),
        "clutch_capacity_nm": Port("Nm", 0.0, "static torque capacity mu_s n_f r_m F_n"),
        "slip_rpm": Port("r/min", 0.0, "clutch slip engine - ISG"),
        "clutch_locked": Port("-", 0.0, "1 locked, 0 slipping / open"),
        "acceleration_mps2": Port("m/s^2", 0.0, "vehicle acceleration"),
        "jerk_mps3": Port("m/s^3", 0.0, "vehicle jerk (derivative of the 10 Hz low-passed acceleration)"),
        "wheel_torque_nm": Port("Nm", 0.0, "driveline torque at the wheels T_w (before brakes and road loads)"),
        "road_load_n": Port("N", 0.0, "total resistive force of seed 001 eq 94, brakes included"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("driveline.yaml")
    INPUT_ORDER = ("engine_torque_nm", "isg_torque_nm", "clutch_force_n", "gear", "brake_torque_nm", "grade_pct")
    OUTPUT_ORDER = tuple(OUTPUTS)

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    STATE_NAMES: ClassVar[tuple[str, ...]] = STATE_NAMES

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_SUBSTEP])

    def kinetic_energy_j(self) -> float:
        return float(kinetic_energy(self.x, self.p))
