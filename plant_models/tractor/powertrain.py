"""The tractor's parallel-hybrid powertrain plant of seed 004 (Fig 3.1): engine, torque converter with
lock-up, gear/clutch mechanism, motor/generator, battery, 5-speed automatic with final drive, vehicle.

The components are coupled in one compiled loop at the coupling step ``coupling_step_s`` (1 ms).
Three bodies carry the speeds (ideal gears, so each is rigid through its gears):

- the crankshaft ``w_e`` (engine inertia J_e, plus the rotor's 16 J_m while the machine is on gear A);
- the transmission input ``w_in`` (turbine, transfer shaft, gears D/E/F/I: J_t, chosen, plus the
  rotor's J_m while the machine is on gear C); with a gear engaged it turns with the wheels,
  ``w_in = Np i_fd V / R_wheel`` (3.6), and its inertia is reflected into the vehicle mass;
- the vehicle (eq 3.9, plant_models/tractor/vehicle.py).

While the lock-up clutch is locked the crankshaft joins the transmission input (``w_e = w_in`` for the
1:1 pairs): engine, turbine/transfer shaft and, in gear, the wheels are one body. Each coupling step

1. the engine (eq 3.1, lug curve x throttle; fires at 600, stops below 590 r/min) at ``w_e``;
2. the mechanism (sec. 3.5) gives the rotor speed (``w_t`` on gear C, ``-4 w_e`` on gear A) and the
   generator's load on the crankshaft (at most 25 % of the engine power); the motor/generator (sec.
   3.2.1: envelope, lag Tc) advances at that speed; the battery (sec. 3.2.3) supplies the DC power of
   the torque the mechanism transmits (a battery at an SOC limit supplies none: no torque then);
3. the converter (eqs 3.2-3.4; locked: 1:1 the torque the engine side puts through) and the
   mechanism's sum give the transmission input torque, the transmission (eqs 3.5-3.8, shift logic
   every 10 ms on the vehicle speed and ``ice_throttle_pct``) the axle torque;
4. the bodies advance: in gear the vehicle (ODE3, the shafts' inertia reflected,
   ``m_r = mu_r (Np i_fd / R)^2 J``), a free crankshaft ``J dw_e/dt = T_e - T_imp - T_gen`` and, in
   neutral, a free transmission input ``J dw_in/dt = T_in`` (explicit Euler at the coupling step:
   the converter's fastest mode is ~30 ms).

When the constraints change (the lock-up engages or releases, a gear shifts) the joined bodies take
the speed that keeps their momentum (an ideal clutch or shift is an inelastic impact); the energy the
impact dissipates is summed in ``lockup_loss_kj``. The rotor is taken at the speed its gear imposes
(its 0.2 kg m^2 counted in the inertias, its jump on coupling not).

Inputs are the VCU's commands as the ECUs on the bus receive them, plus brake, grade and the drawbar
load (a load car; not on the bus). Outputs are every feedback signal of ``dbc/tractor_hev.dbc``
(clamped to the signals' ranges where the physics may leave them) and the plant's forces and powers.

Parameters: ``powertrain.yaml`` plus each component's own YAML; a rig config overrides a component
value with a prefixed name, e.g. ``vehicle.mass_kg: 19958`` or ``transmission.final_drive_ratio: 6``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, cast

import numpy as np
from numba import types

from plant_models.integrators import FloatArray, SignedKernel, kernel, workspace
from plant_models.tractor import battery as bat
from plant_models.tractor import engine as eng
from plant_models.tractor import mechanism as mech
from plant_models.tractor import motor_generator as mg
from plant_models.tractor import torque_converter as tc
from plant_models.tractor import transmission as tr
from plant_models.tractor import vehicle as veh
from rig.errors import ConfigError
from rig.model import Model, Params, Port, load_params, split_component_overrides

RPM = 30.0 / math.pi  # r/min per rad/s
KMH = 3.6  # km/h per m/s

COMPONENTS = (
    "engine",
    "torque_converter",
    "mechanism",
    "motor_generator",
    "battery",
    "transmission",
    "vehicle",
)

MG_OFF, MG_MOTOR, MG_GENERATOR, MG_FAULT = 0, 1, 2, 3  # MG_ModeRequest / MG_State

# the powertrain's own state (shafts and constraint bookkeeping)
XS_WE = 0  # crankshaft speed [rad/s]
XS_WIN = 1  # transmission input speed [rad/s]
XS_GEAR = 2  # gear engaged at the last coupling step [-]
XS_LOCKED = 3  # lock-up state at the last coupling step [0/1]
XS_LOSS = 4  # energy dissipated by constraint changes (lock-up, shifts) [J]
NXS = 5

# the powertrain's own outputs, left by the coupling loop
YS_T_IN = 0  # transmission input torque [N m]
YS_T_AXLE = 1  # axle torque after the final drive [N m]
YS_T_TX = 2  # rotor torque the mechanism transmits [N m]
YS_P_EL = 3  # machine DC power [W], > 0 drawn from the battery
YS_J_IN = 4  # inertia on the transmission input (locked: with the crankshaft) [kg m^2]
NYS = 5

# packed own parameters
PS_HC = 0  # coupling step [s]
PS_J_T = 1  # transmission input (turbine + transfer shaft) inertia [kg m^2]
PS_NT = 2  # coupling steps per shift-logic evaluation [-]
NPS = 3


@kernel(inline="always")
def config(xt: Any, uc: Any, pt: Any, pv: Any) -> tuple[float, float, bool]:  # pragma: no cover - compiled
    """(gear, n = w_in per V [rad/m] (0 in neutral), lock-up engaged)."""
    gear = xt[tr.X_GEAR]
    n = tr.signed_ratio(gear, pt) * pt[tr.P_FD] / pv[veh.P_R]
    return gear, n, uc[tc.U_LOCKUP] >= 0.5


@kernel(inline="always")
def inertias(
    um: Any, pe: Any, pm: Any, pg: Any, ps: Any
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """(J on the crankshaft, J on the transmission input [kg m^2], k = w_e / w_in when locked)."""
    k = pm[mech.P_R_FI] / pm[mech.P_R_HD]  # w_H = r_FI w_in / r_HD, locked: w_e = w_H
    j_m = 1.0 / pg[mg.P_INV_J]
    j_cr = 1.0 / pe[eng.P_INV_J]
    j_in = ps[PS_J_T] * k * k
    pos = mech.position(um)
    if um[mech.U_CLUTCH] >= 0.5 and pos == mech.MOTOR:
        r = pm[mech.P_R_FI] / pm[mech.P_R_CE]
        j_in += j_m * r * r
    elif um[mech.U_CLUTCH] >= 0.5 and pos == mech.GENERATOR:
        j_cr += j_m * pm[mech.P_R_AG] * pm[mech.P_R_AG]
    return j_cr, j_in, k


@kernel(inline="always")
def merge(
    xs: Any, xv: Any, pv: Any, n: float, locked: bool, j_cr: float, j_in: float, k: float
) -> None:  # pragma: no cover - compiled
    """Momentum-conserving speeds for the bodies the new constraints join; the loss summed [J]."""
    m = pv[veh.P_MASS]
    v, w_e, w_in = xv[veh.X_SPEED], xs[XS_WE], xs[XS_WIN]
    e0 = 0.5 * (m * v * v + j_cr * w_e * w_e + j_in * w_in * w_in)
    if n != 0.0:
        num = m * v + n * j_in * w_in
        den = m + n * n * j_in
        if locked:
            num += n * k * j_cr * w_e
            den += n * n * k * k * j_cr
        v = num / den
        w_in = n * v
        if locked:
            w_e = k * w_in
        xv[veh.X_SPEED] = v
        xv[veh.X_DIRECTION] = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
    elif locked:
        w_e = (j_cr * w_e + j_in / k * w_in) / (j_cr + j_in / (k * k))
        w_in = w_e / k
    xs[XS_WE] = w_e
    xs[XS_WIN] = w_in
    e1 = 0.5 * (m * v * v + j_cr * w_e * w_e + j_in * w_in * w_in)
    xs[XS_LOSS] += max(e0 - e1, 0.0)


@kernel(inline="always")
def torques(
    t: float,
    xs: Any,
    ps: Any,
    xe: Any,
    ue: Any,
    pe: Any,
    we: Any,
    he: float,
    ye: Any,
    uc: Any,
    pc: Any,
    yc: Any,
    xm: Any,
    um: Any,
    pm: Any,
    ym: Any,
    xg: Any,
    ug: Any,
    pg: Any,
    wg: Any,
    hg: float,
    yg: Any,
    xb: Any,
    ub: Any,
    pb: Any,
    yb: Any,
    advance: bool,
) -> None:  # pragma: no cover - compiled
    """Steps 1-3 at the present speeds: engine, machine (advanced over a coupling step when
    ``advance``), converter and mechanism; the battery's power demand set (not advanced)."""
    hc = ps[PS_HC]
    w_e, w_in = xs[XS_WE], xs[XS_WIN]
    ue[eng.U_SPEED] = w_e * RPM
    if advance:
        eng.advance(t, xe, ue, pe, hc, 1, we)  # imposed speed: the start/stop latch
    eng.outputs(t, xe, ue, pe, ye)
    um[mech.U_ENGINE_SPEED] = w_e * RPM
    um[mech.U_INPUT_SPEED] = w_in * RPM
    um[mech.U_ENGINE_POWER] = ye[eng.Y_FULL_LOAD_POWER]
    um[mech.U_CONVERTER_TORQUE] = 0.0
    um[mech.U_MOTOR_TORQUE] = xg[mg.X_TORQUE]
    mech.outputs(t, xm, um, pm, ym)
    ug[mg.U_SPEED] = ym[mech.Y_MOTOR_SPEED]
    if advance:
        ng = max(1, round(hc / hg))
        mg.advance(t, xg, ug, pg, hc / ng, ng, wg)
    mg.outputs(t, xg, ug, pg, yg)
    um[mech.U_MOTOR_TORQUE] = yg[mg.Y_TORQUE]
    mech.outputs(t, xm, um, pm, ym)
    w_m = ym[mech.Y_MOTOR_SPEED] / RPM
    p_el = mg.electrical_power(ym[mech.Y_MOTOR_TORQUE_TX], w_m, pg)
    i, limited = bat.current_for_power(p_el, xb[bat.X_SOC], pb)
    if limited > 0.5 and i == 0.0 and p_el != 0.0:  # the BMS refuses: no power, no torque
        um[mech.U_MOTOR_TORQUE] = 0.0
        mech.outputs(t, xm, um, pm, ym)
        p_el = 0.0
    ub[bat.U_POWER] = p_el
    uc[tc.U_ENGINE_SPEED] = w_e * RPM
    uc[tc.U_TURBINE_SPEED] = ym[mech.Y_CONVERTER_SPEED]
    uc[tc.U_LOCKUP_TORQUE] = ye[eng.Y_TORQUE] - ym[mech.Y_ENGINE_LOAD]
    tc.outputs(t, xm, uc, pc, yc)
    um[mech.U_CONVERTER_TORQUE] = yc[tc.Y_TURBINE_TORQUE]
    mech.outputs(t, xm, um, pm, ym)


@kernel
def evaluate(
    t: float,
    xs: Any,
    ps: Any,
    ys: Any,
    xe: Any,
    ue: Any,
    pe: Any,
    we: Any,
    he: float,
    ye: Any,
    uc: Any,
    pc: Any,
    yc: Any,
    xm: Any,
    um: Any,
    pm: Any,
    ym: Any,
    xg: Any,
    ug: Any,
    pg: Any,
    wg: Any,
    hg: float,
    yg: Any,
    xb: Any,
    ub: Any,
    pb: Any,
    yb: Any,
    xt: Any,
    ut: Any,
    pt: Any,
    yt: Any,
    xv: Any,
    uv: Any,
    pv: Any,
    yv: Any,
) -> None:  # pragma: no cover - compiled
    """Every component's outputs at the present state (no advance), the own outputs in ys."""
    _, n, _ = config(xt, uc, pt, pv)
    torques(
        t,
        xs,
        ps,
        xe,
        ue,
        pe,
        we,
        he,
        ye,
        uc,
        pc,
        yc,
        xm,
        um,
        pm,
        ym,
        xg,
        ug,
        pg,
        wg,
        hg,
        yg,
        xb,
        ub,
        pb,
        yb,
        False,
    )
    bat.outputs(t, xb, ub, pb, yb)
    t_in = ym[mech.Y_INPUT_TORQUE]
    ut[tr.U_TURBINE_TORQUE] = t_in
    ut[tr.U_TURBINE_SPEED] = xs[XS_WIN] * RPM
    ut[tr.U_VEHICLE_SPEED] = xv[veh.X_SPEED] * KMH
    tr.outputs(t, xt, ut, pt, yt)
    uv[veh.U_AXLE_TORQUE] = n * pv[veh.P_R] * t_in
    veh.outputs(t, xv, uv, pv, yv)
    ys[YS_T_IN] = t_in
    ys[YS_T_AXLE] = uv[veh.U_AXLE_TORQUE]
    ys[YS_T_TX] = ym[mech.Y_MOTOR_TORQUE_TX]
    ys[YS_P_EL] = ub[bat.U_POWER]


@kernel(inline="always")
def hold(xt: Any, gear_limit: float) -> None:  # pragma: no cover - compiled
    """The range hold: no gear above ``gear_limit`` (>= 1; below 1 no hold)."""
    lim = round(gear_limit)
    if lim >= 1 and xt[tr.X_GEAR] > lim:
        xt[tr.X_GEAR] = float(lim)


@kernel
def couple(
    t: float,
    dt: float,
    gear_limit: float,
    xs: Any,
    ps: Any,
    ys: Any,
    xe: Any,
    ue: Any,
    pe: Any,
    we: Any,
    he: float,
    ye: Any,
    uc: Any,
    pc: Any,
    yc: Any,
    xm: Any,
    um: Any,
    pm: Any,
    ym: Any,
    xg: Any,
    ug: Any,
    pg: Any,
    wg: Any,
    hg: float,
    yg: Any,
    xb: Any,
    ub: Any,
    pb: Any,
    wb: Any,
    hb: float,
    yb: Any,
    xt: Any,
    ut: Any,
    pt: Any,
    wt: Any,
    ht: float,
    yt: Any,
    xv: Any,
    uv: Any,
    pv: Any,
    wv: Any,
    hv: float,
    yv: Any,
) -> float:  # pragma: no cover - compiled
    """Advance the coupled plant from t by dt [s] in coupling steps; outputs left in the y arrays.
    ``gear_limit``: the highest gear the shift logic may engage (below 1: no hold)."""
    hc = ps[PS_HC]
    n_steps = max(1, round(dt / hc))
    nt = int(ps[PS_NT])
    nv = max(1, round(hc / hv))
    k0 = round(t / hc)
    mu_r = pv[veh.P_MU_R]
    for k in range(n_steps):
        gear, n, locked = config(xt, uc, pt, pv)
        j_cr, j_in, kk = inertias(um, pe, pm, pg, ps)
        if gear != xs[XS_GEAR] or locked != (xs[XS_LOCKED] > 0.5):
            merge(xs, xv, pv, n, locked, j_cr, j_in, kk)  # an ideal clutch / shift: inelastic impact
            xs[XS_GEAR] = gear
            xs[XS_LOCKED] = 1.0 if locked else 0.0
        # 1-3. torques at the present speeds
        torques(
            t,
            xs,
            ps,
            xe,
            ue,
            pe,
            we,
            he,
            ye,
            uc,
            pc,
            yc,
            xm,
            um,
            pm,
            ym,
            xg,
            ug,
            pg,
            wg,
            hg,
            yg,
            xb,
            ub,
            pb,
            yb,
            True,
        )
        bat.advance(t, xb, ub, pb, hc, 1, wb)
        t_e = ye[eng.Y_TORQUE]
        t_gen = ym[mech.Y_ENGINE_LOAD]
        t_in = ym[mech.Y_INPUT_TORQUE]
        j_tot = j_in + (kk * kk * j_cr if locked else 0.0)
        # 4. the bodies
        if n != 0.0:
            uv[veh.U_AXLE_TORQUE] = n * pv[veh.P_R] * t_in  # T_axle = Np i_fd T_in
            uv[veh.U_REFLECTED_MASS] = mu_r * n * n * j_tot
            veh.advance(t, xv, uv, pv, hc / nv, nv, wv)
            xs[XS_WIN] = n * xv[veh.X_SPEED]  # (3.6) and the final drive
            if locked:
                xs[XS_WE] = kk * xs[XS_WIN]
            else:
                xs[XS_WE] = max(
                    xs[XS_WE] + hc * (t_e - yc[tc.Y_IMPELLER_TORQUE] - t_gen) / j_cr, 0.0
                )  # (3.1)
        else:
            uv[veh.U_AXLE_TORQUE] = 0.0
            uv[veh.U_REFLECTED_MASS] = 0.0
            veh.advance(t, xv, uv, pv, hc / nv, nv, wv)
            if locked:
                w_in = max(xs[XS_WIN] + hc * t_in / j_tot, 0.0)
                xs[XS_WIN] = w_in
                xs[XS_WE] = kk * w_in
            else:
                xs[XS_WE] = max(
                    xs[XS_WE] + hc * (t_e - yc[tc.Y_IMPELLER_TORQUE] - t_gen) / j_cr, 0.0
                )  # (3.1)
                xs[XS_WIN] = xs[XS_WIN] + hc * t_in / j_in
        t += hc
        # the shift logic every 10 ms, on the vehicle speed, the throttle demand and the acceleration
        ut[tr.U_VEHICLE_SPEED] = xv[veh.X_SPEED] * KMH
        if (k0 + k + 1) % nt == 0:
            ut[tr.U_ACCEL] = veh.acceleration(xv[veh.X_SPEED], uv, pv)  # for the upshift inhibit
            tr.advance(t, xt, ut, pt, ht, 1, wt)
            hold(xt, gear_limit)
        ys[YS_T_IN] = t_in
        ys[YS_J_IN] = j_tot
    evaluate(
        t,
        xs,
        ps,
        ys,
        xe,
        ue,
        pe,
        we,
        he,
        ye,
        uc,
        pc,
        yc,
        xm,
        um,
        pm,
        ym,
        xg,
        ug,
        pg,
        wg,
        hg,
        yg,
        xb,
        ub,
        pb,
        yb,
        xt,
        ut,
        pt,
        yt,
        xv,
        uv,
        pv,
        yv,
    )
    return t


@kernel
def set_inputs(
    ue: Any,
    uc: Any,
    um: Any,
    ug: Any,
    ut: Any,
    uv: Any,
    ice_enable: float,
    ice_throttle_pct: float,
    mg_mode: float,
    mg_motor_torque_nm: float,
    mg_gen_torque_nm: float,
    tc_lockup: float,
    motor_clutch: float,
    synchro_position: float,
    gear_selector: float,
    brake_pct: float,
    grade_deg: float,
    drawbar_load_kn: float,
) -> None:  # pragma: no cover - compiled
    """The commands into the components' input vectors; the machine's demand by MG_ModeRequest."""
    ue[eng.U_ENABLE] = ice_enable
    ue[eng.U_THROTTLE] = ice_throttle_pct
    mode = round(mg_mode)
    if mode == MG_MOTOR:
        ug[mg.U_TORQUE_DEMAND] = mg_motor_torque_nm
    elif mode == MG_GENERATOR:
        ug[mg.U_TORQUE_DEMAND] = mg_gen_torque_nm
    else:
        ug[mg.U_TORQUE_DEMAND] = 0.0
    uc[tc.U_LOCKUP] = tc_lockup
    um[mech.U_CLUTCH] = motor_clutch
    um[mech.U_SYNCHRO] = synchro_position
    ut[tr.U_THROTTLE] = ice_throttle_pct
    ut[tr.U_SELECTOR] = gear_selector
    ut[tr.U_LOAD_INHIBIT] = 1.0  # the TCU's upshift inhibit under load, on the vehicle acceleration
    uv[veh.U_BRAKE] = brake_pct
    uv[veh.U_GRADE] = grade_deg
    uv[veh.U_DRAWBAR_LOAD] = drawbar_load_kn


@kernel(inline="always")
def clamp(v: float, lo: float, hi: float) -> float:  # pragma: no cover - compiled
    """v limited to [lo, hi] (the DBC range of the signal it is bound to)."""
    return float(min(max(v, lo), hi))


@kernel
def publish(
    mg_mode: float, xs: Any, ys: Any, ye: Any, yc: Any, ym: Any, yg: Any, yb: Any, yt: Any, yv: Any, pb: Any
) -> tuple[float, ...]:  # pragma: no cover - compiled
    """The component output vectors -> the plant's outputs, in ``Powertrain.OUTPUTS`` order; the bus
    signals clamped to their DBC ranges."""
    mode = round(mg_mode)
    state = float(mode) if MG_OFF <= mode <= MG_GENERATOR else float(MG_OFF)
    i = yb[bat.Y_CURRENT]
    w_m = ym[mech.Y_MOTOR_SPEED] / RPM
    return (
        clamp(ye[eng.Y_SPEED], 0.0, 3000.0),
        clamp(ye[eng.Y_TORQUE], -500.0, 2500.0),
        state,
        clamp(ym[mech.Y_MOTOR_SPEED], -12000.0, 12000.0),
        clamp(ys[YS_T_TX], -400.0, 400.0),
        clamp(yg[mg.Y_TORQUE_AVAILABLE], 0.0, 400.0),
        clamp(yb[bat.Y_SOC_PCT], 0.0, 100.0),
        clamp(yb[bat.Y_VOLTAGE], 0.0, 300.0),
        clamp(i, -1000.0, 1000.0),
        clamp(yc[tc.Y_SPEED_RATIO], 0.0, 2.0),
        clamp(yt[tr.Y_GEAR], -1.0, 5.0),
        clamp(yv[veh.Y_SPEED_KMH], -40.0, 100.0),
        clamp(yv[veh.Y_DRAWBAR_PULL], -200.0, 200.0),
        # unclamped plant values (not on the bus)
        ye[eng.Y_SPEED],
        ye[eng.Y_POWER] / 1000.0,
        ye[eng.Y_FULL_LOAD_TORQUE],
        ye[eng.Y_RUNNING],
        ys[YS_T_TX] * w_m / 1000.0,
        ys[YS_P_EL] / 1000.0,
        ym[mech.Y_GEN_POWER] / 1000.0,
        ym[mech.Y_GEN_POWER_LIMIT] / 1000.0,
        ym[mech.Y_GEN_TORQUE_LIMIT],
        yg[mg.Y_TORQUE],
        yb[bat.Y_SOC_PCT],
        i,
        pb[bat.P_VOC] * i / 1000.0,
        yc[tc.Y_IMPELLER_TORQUE],
        yc[tc.Y_TURBINE_TORQUE],
        yc[tc.Y_LOCKED],
        xs[XS_WIN] * RPM,
        ys[YS_T_IN],
        ys[YS_T_AXLE],
        yv[veh.Y_SPEED_KMH],
        yv[veh.Y_WHEEL_SPEED],
        yv[veh.Y_ACCELERATION],
        yv[veh.Y_TRACTION] / 1000.0,
        yv[veh.Y_ROLL] / 1000.0,
        yv[veh.Y_DRAG],
        yv[veh.Y_DAMP],
        yv[veh.Y_GRAVITY] / 1000.0,
        yv[veh.Y_BRAKE] / 1000.0,
        yv[veh.Y_DRAWBAR_LOAD] / 1000.0,
        yv[veh.Y_DRAWBAR_PULL],
        xs[XS_LOSS] / 1000.0,
        ys[YS_J_IN],
    )


N_OUTPUTS = 45  # len(Powertrain.OUTPUTS), what publish returns
N_INPUTS = 13
_F64: Any = types.float64
_V, _W = _F64[::1], _F64[:, ::1]
_FULL = (_V, _V, _V, _W, _F64, _V)  # x, u, p, w, h, y
PLANT_STEP_SIGNATURE: Any = cast(Any, types).UniTuple(_F64, N_OUTPUTS)(
    *([_F64] * (2 + N_INPUTS)),
    _V,
    _V,
    _V,  # t, dt, inputs; xs, ps, ys
    *_FULL,
    _V,
    _V,
    _V,
    _V,
    _V,
    _V,
    _V,
    *_FULL,
    *_FULL,
    *_FULL,
    *_FULL,
)


def _plant_step(
    t: float,
    dt: float,
    ice_enable: float,
    ice_throttle_pct: float,
    mg_mode: float,
    mg_motor_torque_nm: float,
    mg_gen_torque_nm: float,
    tc_lockup: float,
    motor_clutch: float,
    synchro_position: float,
    gear_selector: float,
    brake_pct: float,
    grade_deg: float,
    drawbar_load_kn: float,
    gear_limit: float,
    xs: Any,
    ps: Any,
    ys: Any,
    xe: Any,
    ue: Any,
    pe: Any,
    we: Any,
    he: float,
    ye: Any,
    uc: Any,
    pc: Any,
    yc: Any,
    xm: Any,
    um: Any,
    pm: Any,
    ym: Any,
    xg: Any,
    ug: Any,
    pg: Any,
    wg: Any,
    hg: float,
    yg: Any,
    xb: Any,
    ub: Any,
    pb: Any,
    wb: Any,
    hb: float,
    yb: Any,
    xt: Any,
    ut: Any,
    pt: Any,
    wt: Any,
    ht: float,
    yt: Any,
    xv: Any,
    uv: Any,
    pv: Any,
    wv: Any,
    hv: float,
    yv: Any,
) -> tuple[float, ...]:  # pragma: no cover - compiled
    """One rig step of dt [s]: :func:`set_inputs`, :func:`couple`, :func:`publish` in one compiled call."""
    set_inputs(
        ue,
        uc,
        um,
        ug,
        ut,
        uv,
        ice_enable,
        ice_throttle_pct,
        mg_mode,
        mg_motor_torque_nm,
        mg_gen_torque_nm,
        tc_lockup,
        motor_clutch,
        synchro_position,
        gear_selector,
        brake_pct,
        grade_deg,
        drawbar_load_kn,
    )
    couple(
        t,
        dt,
        gear_limit,
        xs,
        ps,
        ys,
        xe,
        ue,
        pe,
        we,
        he,
        ye,
        uc,
        pc,
        yc,
        xm,
        um,
        pm,
        ym,
        xg,
        ug,
        pg,
        wg,
        hg,
        yg,
        xb,
        ub,
        pb,
        wb,
        hb,
        yb,
        xt,
        ut,
        pt,
        wt,
        ht,
        yt,
        xv,
        uv,
        pv,
        wv,
        hv,
        yv,
    )
    return publish(mg_mode, xs, ys, ye, yc, ym, yg, yb, yt, yv, pb)


plant_step = SignedKernel(_plant_step, PLANT_STEP_SIGNATURE)


@kernel
def reset_outputs(
    gear_limit: float,
    xs: Any,
    ps: Any,
    ys: Any,
    xe: Any,
    ue: Any,
    pe: Any,
    we: Any,
    he: float,
    ye: Any,
    uc: Any,
    pc: Any,
    yc: Any,
    xm: Any,
    um: Any,
    pm: Any,
    ym: Any,
    xg: Any,
    ug: Any,
    pg: Any,
    wg: Any,
    hg: float,
    yg: Any,
    xb: Any,
    ub: Any,
    pb: Any,
    yb: Any,
    xt: Any,
    ut: Any,
    pt: Any,
    yt: Any,
    xv: Any,
    uv: Any,
    pv: Any,
    yv: Any,
) -> None:  # pragma: no cover - compiled
    """At reset: the gear for the inputs, the shafts on the vehicle where the constraints say, the
    engine's latch, and every output at that state."""
    ut[tr.U_VEHICLE_SPEED] = xv[veh.X_SPEED] * KMH
    tr.post_step(0.0, xt, ut, pt)
    hold(xt, gear_limit)
    gear, n, locked = config(xt, uc, pt, pv)
    _, _, k = inertias(um, pe, pm, pg, ps)
    if n != 0.0:
        xs[XS_WIN] = n * xv[veh.X_SPEED]
    if locked:
        if n != 0.0:
            xs[XS_WE] = k * xs[XS_WIN]
        else:
            xs[XS_WIN] = xs[XS_WE] / k
    xs[XS_GEAR] = gear
    xs[XS_LOCKED] = 1.0 if locked else 0.0
    ue[eng.U_SPEED] = xs[XS_WE] * RPM
    eng.post_step(0.0, xe, ue, pe)
    evaluate(
        0.0,
        xs,
        ps,
        ys,
        xe,
        ue,
        pe,
        we,
        he,
        ye,
        uc,
        pc,
        yc,
        xm,
        um,
        pm,
        ym,
        xg,
        ug,
        pg,
        wg,
        hg,
        yg,
        xb,
        ub,
        pb,
        yb,
        xt,
        ut,
        pt,
        yt,
        xv,
        uv,
        pv,
        yv,
    )


def split_overrides(params: Mapping[str, Any], origin: str) -> dict[str, dict[str, Any]]:
    """Per-component overrides (see :func:`rig.model.split_component_overrides`)."""
    return split_component_overrides(params, COMPONENTS, origin)


class Powertrain(Model):
    """The coupled tractor plant (seed 004 Fig 3.1); ports are the DBC's commands and feedback (see the
    module docstring)."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "ice_enable": Port(
            "0/1", 0.0, "ICE_Enable: 1 fuels the engine (fires at 600 r/min), 0 cuts the fuel"
        ),
        "ice_throttle_pct": Port("%", 0.0, "ICE_ThrottleDemand, 0..100 (also the shift logic's throttle)"),
        "mg_mode": Port("-", 0.0, "MG_ModeRequest: 0 Off, 1 Motor, 2 Generator"),
        "mg_motor_torque_nm": Port("Nm", 0.0, "MG_MotorTorqueDemand, rotor frame (applied in Motor)"),
        "mg_gen_torque_nm": Port("Nm", 0.0, "MG_GenTorqueDemand, rotor frame (applied in Generator)"),
        "tc_lockup": Port("0/1", 0.0, "TC_LockupRequest: 1 locks the converter 1:1"),
        "motor_clutch": Port("0/1", 0.0, "MotorClutch_Request: 1 couples the machine to synchroniser B"),
        "synchro_position": Port(
            "-", 0.0, "Synchro_PositionRequest: 0 Neutral, 1 Motor (C), 2 Generator (A)"
        ),
        "gear_selector": Port("-", 0.0, "Trans_GearRequest: -1 Reverse, 0 Neutral, 1 Drive"),
        "brake_pct": Port("%", 0.0, "Brake_Demand, 0..100 % of the maximum brake force"),
        "grade_deg": Port("deg", 0.0, "road slope, positive uphill (Veh_RoadGrade)"),
        "drawbar_load_kn": Port("kN", 0.0, "load car force on the drawbar (not on the bus: tests set it)"),
        "gear_limit": Port(
            "-", 0.0, "range hold: highest gear the shift logic may engage, 0 none (not on the bus)"
        ),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "ice_speed_rpm": Port("r/min", 0.0, "ICE_Speed (clamped 0..3000)"),
        "ice_torque_nm": Port("Nm", 0.0, "ICE_Torque (clamped -500..2500)"),
        "mg_state": Port("-", 0.0, "MG_State: the mode request echoed (0 Off, 1 Motor, 2 Generator)"),
        "mg_speed_rpm": Port("r/min", 0.0, "MG_Speed, rotor frame (-4 x engine on gear A; +-12000)"),
        "mg_torque_nm": Port("Nm", 0.0, "MG_Torque: rotor torque transmitted (+-400)"),
        "mg_torque_available_nm": Port("Nm", 400.0, "MG_TorqueAvailable: envelope at |MG_Speed| (0..400)"),
        "soc_pct": Port("%", 50.0, "Batt_SOC (0..100)"),
        "battery_voltage_v": Port("V", 200.0, "Batt_Voltage (0..300)"),
        "battery_current_a": Port("A", 0.0, "Batt_Current, + discharging (+-1000)"),
        "tc_speed_ratio": Port("-", 0.0, "TC_SpeedRatio w_turb / w_eng (1 locked; 0..2)"),
        "gear": Port("-", 0.0, "Trans_Gear, -1..5"),
        "ground_speed_kmh": Port("km/h", 0.0, "Veh_GroundSpeed (clamped -40..100)"),
        "drawbar_force_kn": Port("kN", 0.0, "Veh_DrawbarForce: DP = F_traction - RR (sec. 5; +-200)"),
        "engine_speed_rpm": Port("r/min", 0.0, "crankshaft speed, unclamped"),
        "engine_power_kw": Port("kW", 0.0, "T_eng w_e"),
        "engine_full_load_torque_nm": Port("Nm", 0.0, "lug-curve torque at this speed"),
        "engine_running": Port("0/1", 0.0, "fired (600 / 590 r/min latch)"),
        "mg_mechanical_power_kw": Port("kW", 0.0, "rotor torque transmitted x rotor speed"),
        "mg_electrical_power_kw": Port("kW", 0.0, "machine DC power, + drawn from the battery"),
        "generator_power_kw": Port("kW", 0.0, "power from the engine into the machine through A-G"),
        "generator_power_limit_kw": Port("kW", 0.0, "25 % of the engine's full-load power"),
        "generator_torque_limit_nm": Port("Nm", 0.0, "generating rotor torque the 25 % cap allows"),
        "mg_torque_lagged_nm": Port("Nm", 0.0, "machine torque after the lag, before the mechanism"),
        "soc_raw_pct": Port("%", 50.0, "state of charge, unclamped"),
        "battery_current_raw_a": Port("A", 0.0, "battery current, unclamped"),
        "battery_chemical_power_kw": Port("kW", 0.0, "V_oc I: power out of the cells (incl. R I^2)"),
        "tc_impeller_torque_nm": Port("Nm", 0.0, "T_imp, the converter's load on the engine (eq 3.2)"),
        "tc_turbine_torque_nm": Port("Nm", 0.0, "T_turb (eq 3.3; locked: the torque through the clutch)"),
        "tc_locked": Port("0/1", 0.0, "lock-up clutch engaged"),
        "input_speed_rpm": Port("r/min", 0.0, "transmission input (turbine / transfer shaft) speed"),
        "input_torque_nm": Port("Nm", 0.0, "torque into the transmission (converter + motor on gear C)"),
        "wheel_torque_nm": Port("Nm", 0.0, "axle torque after the final drive, T_out of eq 3.10"),
        "vehicle_speed_kmh": Port("km/h", 0.0, "vehicle speed, unclamped"),
        "wheel_speed_rpm": Port("r/min", 0.0, "wheel speed"),
        "acceleration_mps2": Port("m/s^2", 0.0, "vehicle acceleration"),
        "traction_force_kn": Port("kN", 0.0, "F_traction (eq 3.10)"),
        "rolling_force_kn": Port("kN", 0.0, "F_roll (eq 3.13), signed against the motion"),
        "drag_force_n": Port("N", 0.0, "F_drag (eq 3.14)"),
        "damping_force_n": Port("N", 0.0, "F_damp (eq 3.16)"),
        "gravity_force_kn": Port("kN", 0.0, "F_gravity (eq 3.15)"),
        "brake_force_kn": Port("kN", 0.0, "brake force, signed against the motion"),
        "drawbar_load_force_kn": Port("kN", 0.0, "drawbar load applied, signed against the motion"),
        "drawbar_pull_kn": Port("kN", 0.0, "DP, unclamped"),
        "lockup_loss_kj": Port("kJ", 0.0, "energy the lock-up engagements and shifts dissipated, summed"),
        "input_inertia_kgm2": Port(
            "kg m^2", 0.0, "inertia on the transmission input (with the crank if locked)"
        ),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("powertrain.yaml")

    def __init__(self, params: Params | Mapping[str, Any] | str | Path | None = None) -> None:
        overrides = (
            split_overrides(params, "Powertrain")
            if isinstance(params, Mapping) and not isinstance(params, Params)
            else None
        )
        own: Params | Mapping[str, Any] | str | Path | None = overrides["self"] if overrides else params
        resolved = self.resolve_params(own)
        sub = overrides or {c: {} for c in COMPONENTS}
        hc = resolved.number("coupling_step_s", minimum=1e-5, maximum=1e-2)
        for name in ("engine", "motor_generator"):
            sub[name].setdefault("speed_mode", "imposed")
        self.engine = eng.Engine(sub["engine"] or None)
        self.converter = tc.TorqueConverter(sub["torque_converter"] or None)
        self.mechanism = mech.Mechanism(sub["mechanism"] or None)
        self.motor_generator = mg.MotorGenerator(sub["motor_generator"] or None)
        self.battery = bat.Battery(sub["battery"] or None)
        self.transmission = tr.Transmission(sub["transmission"] or None)
        self.vehicle = veh.Vehicle(sub["vehicle"] or None)
        for name, h in (("motor_generator", self.motor_generator.h), ("vehicle", self.vehicle.h)):
            if h > hc * (1 + 1e-9):
                raise ConfigError(
                    f"{resolved.origin}: {name} substep {h:g} s must not exceed the coupling step {hc:g} s."
                )
        nt = self.transmission.h / hc
        if nt < 1 - 1e-9 or abs(nt - round(nt)) > 1e-9:
            raise ConfigError(
                f"{resolved.origin}: transmission substep {self.transmission.h:g} s must be a whole multiple "
                f"of the coupling step {hc:g} s."
            )
        # the coupled engine and machine take their speeds from the shafts
        self.pe = self.engine.p.copy()
        self.pe[eng.P_FREE] = 0.0
        self.pg = self.motor_generator.p.copy()
        self.pg[mg.P_FREE] = 0.0
        self.ps = np.zeros(NPS)
        self.ps[PS_HC] = hc
        self.ps[PS_J_T] = resolved.number("transmission_input_inertia_kgm2", minimum=1e-4, maximum=100.0)
        self.ps[PS_NT] = round(nt)
        self.hc = hc
        super().__init__(resolved)

    def reset(self) -> None:
        c = self
        self.xs = np.zeros(NXS)
        self.ys = np.zeros(NYS)
        self.xs[XS_WE] = self.pe[eng.P_W0]
        self.xe, self.ue, self.ye, self.we = (
            eng.initial_state(self.pe),
            np.zeros(eng.NU),
            np.zeros(eng.NY),
            workspace(eng.NX),
        )
        self.xm = np.zeros(0)
        self.uc, self.yc = np.zeros(tc.NU), np.zeros(tc.NY)
        self.um, self.ym = np.zeros(mech.NU), np.zeros(mech.NY)
        self.xg, self.ug, self.yg, self.wg = (
            mg.initial_state(self.pg),
            np.zeros(mg.NU),
            np.zeros(mg.NY),
            workspace(mg.NX),
        )
        pb, pt, pv = c.battery.p, c.transmission.p, c.vehicle.p
        self.xb, self.ub, self.yb, self.wb = (
            bat.initial_state(pb),
            np.zeros(bat.NU),
            np.zeros(bat.NY),
            workspace(bat.NX),
        )
        self.xt, self.ut, self.yt, self.wt = (
            tr.initial_state(pt),
            np.zeros(tr.NU),
            np.zeros(tr.NY),
            workspace(tr.NX),
        )
        self.xv, self.uv, self.yv, self.wv = (
            veh.initial_state(pv),
            np.zeros(veh.NU),
            np.zeros(veh.NY),
            workspace(veh.NX),
        )
        self._set_inputs()
        self._step: Any = plant_step.get()
        self._arrays = (
            self.xs,
            self.ps,
            self.ys,
            self.xe,
            self.ue,
            self.pe,
            self.we,
            self.engine.h,
            self.ye,
            self.uc,
            c.converter.p,
            self.yc,
            self.xm,
            self.um,
            c.mechanism.p,
            self.ym,
            self.xg,
            self.ug,
            self.pg,
            self.wg,
            self.motor_generator.h,
            self.yg,
            self.xb,
            self.ub,
            pb,
            self.wb,
            c.battery.h,
            self.yb,
            self.xt,
            self.ut,
            pt,
            self.wt,
            c.transmission.h,
            self.yt,
            self.xv,
            self.uv,
            pv,
            self.wv,
            c.vehicle.h,
            self.yv,
        )
        reset_outputs(
            float(self.inputs["gear_limit"]),
            self.xs,
            self.ps,
            self.ys,
            self.xe,
            self.ue,
            self.pe,
            self.we,
            self.engine.h,
            self.ye,
            self.uc,
            c.converter.p,
            self.yc,
            self.xm,
            self.um,
            c.mechanism.p,
            self.ym,
            self.xg,
            self.ug,
            self.pg,
            self.wg,
            self.motor_generator.h,
            self.yg,
            self.xb,
            self.ub,
            pb,
            self.yb,
            self.xt,
            self.ut,
            pt,
            self.yt,
            self.xv,
            self.uv,
            pv,
            self.yv,
        )
        self._set_outputs(
            publish(
                float(self.inputs["mg_mode"]),
                self.xs,
                self.ys,
                self.ye,
                self.yc,
                self.ym,
                self.yg,
                self.yb,
                self.yt,
                self.yv,
                pb,
            )
        )

    def _input_values(self) -> tuple[float, ...]:
        u = self.inputs
        values = tuple(float(u[name]) for name in self.INPUTS)
        for name, v in zip(self.INPUTS, values, strict=True):
            if not math.isfinite(v):
                raise ValueError(f'Powertrain: input "{name}" must be finite, but got {v}.')
        return values

    def _set_inputs(self) -> None:
        set_inputs(self.ue, self.uc, self.um, self.ug, self.ut, self.uv, *self._input_values()[:-1])

    def _set_outputs(self, v: tuple[float, ...]) -> None:
        out = self.outputs
        for name, value in zip(self.OUTPUTS, v, strict=True):
            out[name] = value

    def step(self, t: float, dt: float) -> None:
        if not dt > 0.0:
            raise ConfigError(f"Powertrain.step: expected dt greater than 0 s, but got {dt}.")
        self._set_outputs(self._step(t, dt, *self._input_values(), *self._arrays))

    def states(self) -> dict[str, float]:
        return {
            "crank_speed_radps": float(self.xs[XS_WE]),
            "input_speed_radps": float(self.xs[XS_WIN]),
            "vehicle_speed_mps": float(self.xv[veh.X_SPEED]),
            "mg_torque_nm": float(self.xg[mg.X_TORQUE]),
            "soc": float(self.xb[bat.X_SOC]),
            "gear": float(self.xt[tr.X_GEAR]),
            "engine_running": float(self.xe[eng.X_RUNNING]),
        }


def default_params() -> Params:
    return load_params(Path(__file__).with_name("powertrain.yaml"))


__all__ = ["FloatArray", "Powertrain", "couple", "default_params", "split_overrides"]
