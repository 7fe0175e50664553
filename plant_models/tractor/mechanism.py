"""Parallel-shaft gear and clutch mechanism of the tractor: seed 004 section 3.5, Figs 3.20-3.21.

"The torques from the ICE and motor are added by using two parallel shafts": gear H on the torque
converter's output shaft drives gear D, gear C on the motor shaft drives gear E, both 1:1 ("hence,
transfer losses are neglected"); D, E and F sit on the transfer (counter) shaft, which drives the
transmission input through F and I. Clutch 1 (``motor_clutch``) couples the motor/generator to
synchroniser B, which engages gear C (position ``motor``) or gear A (position ``generator``): "In the
battery charging mode, the gear C disengages and gear A engages to the shaft by synchronizer B and
the gear A takes power from the gear G at a gear ratio of 1:4. A maximum of 25 % power can be
transferred from engine to generator through this mechanism." G turns with the crankshaft.

No state; ideal gears (no loss, no inertia, no backlash). Speeds come from the driveline (the
transmission input), torques from the sources. With ``w_in`` the transmission input speed,
``w_e`` the crankshaft speed, ``r_FI``, ``r_CE``, ``r_HD`` the 1:1 pairs and ``r_AG`` = 4::

    transfer shaft           w_t = r_FI w_in
    converter output (H)     w_H = w_t / r_HD                      (the turbine / lock-up shaft)
    motor position:          w_m = w_t / r_CE,   T_in = r_FI (r_HD T_H + r_CE T_m)
    generator position:      w_m = -r_AG w_e  (gear A turns against G, sec. 3.5: "the motor acts as a
                             generator"),        T_in = r_FI r_HD T_H
                             crank load T_load,e = r_AG T_m (the reaction on G, positive = load)
                             power into the machine P_g = r_AG T_m w_e, capped:
                             P_g <= 25 % x the engine's full-load power at w_e
    neutral, or clutch 1 open: motor decoupled (w_m reported 0, no torque passes), T_in = r_FI r_HD T_H

Sign frame: the motor/generator's torque and speed are in its rotor frame (positive = driving the
transfer shaft forward through gear C), as ``MG_Speed`` in dbc/tractor_hev.dbc: through gear A the
rotor turns backwards at -4 x the engine speed, so charging is a positive rotor torque, and a
negative rotor torque drives the engine (the motor starting it through A).

The 25 % cap: the thesis states the limit, not how the mechanism holds it; here the A-G path
transmits at most ``P_cap / (r_AG w_e)`` of generating rotor torque (``generator_torque_limit_nm``,
for the generator controller; none while the engine stands), the excess not transmitted. The cap's
base is the engine's full-load power at its present speed (``engine_power_available_w``, the
engine's ``full_load_power_w``), its rating at that speed, so the cap does not depend on the load it
limits. Motoring through A (engine start) is not capped.

Units: ports in Nm, r/min, W; packed parameters SI (N m, rad/s).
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

NX = 0  # no state: ideal gears

# synchroniser B positions (Synchro_PositionRequest in dbc/tractor_hev.dbc)
NEUTRAL = 0
MOTOR = 1
GENERATOR = 2

# inputs (port units)
U_SYNCHRO = 0  # synchroniser B position 0 neutral / 1 motor (gear C) / 2 generator (gear A) [-]
U_CLUTCH = 1  # motor clutch 1 engaged [0/1]
U_ENGINE_SPEED = 2  # crankshaft speed w_e (gear G) [r/min]
U_INPUT_SPEED = 3  # transmission input shaft speed w_in [r/min]
U_CONVERTER_TORQUE = 4  # torque converter output (turbine or lock-up) torque T_H [Nm]
U_MOTOR_TORQUE = 5  # motor/generator torque T_m, rotor frame [Nm]
U_ENGINE_POWER = 6  # engine full-load power at w_e, the cap's base [W]
NU = 7

# outputs (port units)
Y_INPUT_TORQUE = 0  # torque to the transmission input T_in [Nm]
Y_CONVERTER_SPEED = 1  # converter output shaft speed w_H [r/min]
Y_MOTOR_SPEED = 2  # rotor speed w_m imposed by the gears (0 when decoupled) [r/min]
Y_ENGINE_LOAD = 3  # load torque of the A-G path on the crankshaft [Nm], < 0 when it drives the engine
Y_MOTOR_TORQUE_TX = 4  # rotor torque the mechanism transmits (after the cap, 0 when decoupled) [Nm]
Y_GEN_POWER = 5  # power from the engine into the machine through A-G [W], < 0 when motoring
Y_GEN_POWER_LIMIT = 6  # 25 % cap [W]
Y_GEN_TORQUE_LIMIT = 7  # generating rotor torque the cap allows at this speed [Nm], >= 0
Y_POSITION = 8  # synchroniser position applied (0/1/2; anything else is neutral) [-]
Y_COUPLED = 9  # motor coupled (clutch 1 engaged and B at motor or generator) [0/1]
NY = 10

# packed parameters
P_R_CE = 0  # gear C to E speed ratio w_C / w_E [-]
P_R_HD = 1  # gear H to D speed ratio w_H / w_D [-]
P_R_FI = 2  # transfer shaft to transmission input w_t / w_in [-]
P_R_AG = 3  # gear A to G speed ratio |w_A / w_G| [-]
P_AG_SIGN = 4  # rotation of A against G: -1 (opposite) or +1 [-]
P_CAP = 5  # generator power cap as a fraction of the engine power [-]
P_H = 6  # substep [s]
NP = 7


def pack(params: Params) -> FloatArray:
    """The packed parameter vector ``p``; range checks with one-line errors."""
    o = params.origin
    r_ce = params.number("motor_gear_ratio", minimum=1e-3, maximum=1e3)
    r_hd = params.number("converter_gear_ratio", minimum=1e-3, maximum=1e3)
    r_fi = params.number("transfer_ratio", minimum=1e-3, maximum=1e3)
    r_ag = params.number("generator_gear_ratio", minimum=1e-3, maximum=1e3)
    sign = params.number("generator_rotation", minimum=-1.0, maximum=1.0)
    if sign not in (-1.0, 1.0):
        raise ConfigError(f'{o}: parameter "generator_rotation" must be -1 or 1, but got {sign}.')
    cap = params.number("generator_power_cap_pct", minimum=0.0, maximum=100.0)
    h = params.number("substep_s", minimum=1e-6, maximum=1.0)
    p = np.zeros(NP)
    p[P_R_CE] = r_ce
    p[P_R_HD] = r_hd
    p[P_R_FI] = r_fi
    p[P_R_AG] = r_ag
    p[P_AG_SIGN] = sign
    p[P_CAP] = cap / 100.0
    p[P_H] = h
    return p


@njit(cache=True)
def initial_state(p: Any) -> Any:  # pragma: no cover - compiled
    """x0: empty (no state)."""
    return np.zeros(NX)


@kernel(inline="always")
def position(u: Any) -> int:  # pragma: no cover - compiled
    """Synchroniser position: the input rounded; anything but motor or generator is neutral."""
    s = u[U_SYNCHRO]
    if 0.5 <= s < 1.5:
        return MOTOR
    if 1.5 <= s < 2.5:
        return GENERATOR
    return NEUTRAL


@kernel(inline="always")
def generator_torque_limit(w_e: float, p_avail: float, p: Any) -> float:  # pragma: no cover - compiled
    """Generating rotor torque [N m] the cap allows at crank speed w_e [rad/s]: P_cap / (r_AG w_e);
    0 while the engine stands or turns backwards (no power to take)."""
    if w_e <= 0.0:
        return 0.0
    return float(p[P_CAP] * max(p_avail, 0.0) / (p[P_R_AG] * w_e))


@kernel
def post_step(t: float, x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    """No state, nothing to do."""


@kernel
def outputs(t: float, x: Any, u: Any, p: Any, y: Any) -> None:  # pragma: no cover - compiled
    """Outputs in place (see ``Y_*``)."""
    pos = position(u)
    coupled = u[U_CLUTCH] >= 0.5 and pos != NEUTRAL
    w_e = u[U_ENGINE_SPEED] * RPM
    w_t = p[P_R_FI] * u[U_INPUT_SPEED] * RPM  # transfer shaft
    t_h = u[U_CONVERTER_TORQUE]
    t_m = u[U_MOTOR_TORQUE]
    p_lim = p[P_CAP] * max(u[U_ENGINE_POWER], 0.0)
    t_lim = generator_torque_limit(w_e, u[U_ENGINE_POWER], p)
    transfer_torque = p[P_R_HD] * t_h  # H -> D, 1:1
    w_m = 0.0
    t_tx = 0.0
    load = 0.0
    p_gen = 0.0
    if coupled and pos == MOTOR:
        w_m = w_t / p[P_R_CE]  # C <- E
        t_tx = t_m
        transfer_torque += p[P_R_CE] * t_m  # C -> E, torques added on the transfer shaft
    elif coupled:  # generator: gear A on G
        w_m = p[P_AG_SIGN] * p[P_R_AG] * w_e
        gen = -p[P_AG_SIGN] * t_m  # rotor torque resisting G (> 0 when generating at w_e > 0)
        if gen > t_lim:
            gen = t_lim  # the 25 % cap
        t_tx = -p[P_AG_SIGN] * gen
        load = p[P_R_AG] * gen  # reaction on the crankshaft
        p_gen = load * w_e
    y[Y_INPUT_TORQUE] = p[P_R_FI] * transfer_torque  # F -> I
    y[Y_CONVERTER_SPEED] = w_t / p[P_R_HD] / RPM
    y[Y_MOTOR_SPEED] = w_m / RPM
    y[Y_ENGINE_LOAD] = load
    y[Y_MOTOR_TORQUE_TX] = t_tx
    y[Y_GEN_POWER] = p_gen
    y[Y_GEN_POWER_LIMIT] = p_lim
    y[Y_GEN_TORQUE_LIMIT] = t_lim
    y[Y_POSITION] = float(pos)
    y[Y_COUPLED] = 1.0 if coupled else 0.0


@kernel
def advance(
    t: float, x: Any, u: Any, p: Any, h: float, n: int, w: Any
) -> float:  # pragma: no cover - compiled
    """No state to integrate; returns the end time t + n h [s]."""
    return t + n * h


INPUT_INDEX = {
    "synchroniser": U_SYNCHRO,
    "motor_clutch": U_CLUTCH,
    "engine_speed_rpm": U_ENGINE_SPEED,
    "input_speed_rpm": U_INPUT_SPEED,
    "converter_torque_nm": U_CONVERTER_TORQUE,
    "motor_torque_nm": U_MOTOR_TORQUE,
    "engine_power_available_w": U_ENGINE_POWER,
}
OUTPUT_INDEX = {
    "input_torque_nm": Y_INPUT_TORQUE,
    "converter_speed_rpm": Y_CONVERTER_SPEED,
    "motor_speed_rpm": Y_MOTOR_SPEED,
    "engine_load_torque_nm": Y_ENGINE_LOAD,
    "motor_torque_transmitted_nm": Y_MOTOR_TORQUE_TX,
    "generator_power_w": Y_GEN_POWER,
    "generator_power_limit_w": Y_GEN_POWER_LIMIT,
    "generator_torque_limit_nm": Y_GEN_TORQUE_LIMIT,
    "position": Y_POSITION,
    "motor_coupled": Y_COUPLED,
}


class Mechanism(CompiledModel):
    """The tractor's parallel-shaft gear and clutch mechanism (seed 004 sec. 3.5): engine and motor
    torques added 1:1 on the transfer shaft, or the engine driving the generator 1:4, at most 25 %
    of its power."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "synchroniser": Port("-", 0.0, "synchroniser B: 0 neutral, 1 motor (gear C), 2 generator (gear A)"),
        "motor_clutch": Port("0/1", 0.0, "clutch 1 engaged: the motor/generator coupled to synchroniser B"),
        "engine_speed_rpm": Port("r/min", 0.0, "crankshaft speed (gear G)"),
        "input_speed_rpm": Port("r/min", 0.0, "transmission input shaft speed (from the driveline)"),
        "converter_torque_nm": Port("Nm", 0.0, "torque converter output torque (turbine or lock-up), gear H"),
        "motor_torque_nm": Port("Nm", 0.0, "motor/generator torque in its rotor frame"),
        "engine_power_available_w": Port("W", 0.0, "engine full-load power at its speed (cap base)"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "input_torque_nm": Port("Nm", 0.0, "torque to the transmission input (engine + motor when added)"),
        "converter_speed_rpm": Port("r/min", 0.0, "converter output shaft speed (gear H), 1:1 transfer"),
        "motor_speed_rpm": Port("r/min", 0.0, "rotor speed the gears impose (-4 x engine via A)"),
        "engine_load_torque_nm": Port("Nm", 0.0, "load of the generator path on the crankshaft (4 x rotor)"),
        "motor_torque_transmitted_nm": Port("Nm", 0.0, "rotor torque transmitted (after the cap)"),
        "generator_power_w": Port("W", 0.0, "power from the engine into the machine through A-G"),
        "generator_power_limit_w": Port("W", 0.0, "25 % of the engine's full-load power"),
        "generator_torque_limit_nm": Port("Nm", 0.0, "generating rotor torque the cap allows at this speed"),
        "position": Port("-", 0.0, "synchroniser position applied (0/1/2)"),
        "motor_coupled": Port("0/1", 0.0, "motor/generator coupled (clutch 1 and B at motor or generator)"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("mechanism.yaml")

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    INPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(INPUT_INDEX)
    OUTPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(OUTPUT_INDEX)
    STATE_NAMES: ClassVar[tuple[str, ...]] = ()

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_H])
