"""Diesel engine of the tractor: the John Deere PSS 9.0 L of seed 004 section 3.3, eq (3.1), Table I.

"ICE is modeled as a lug curve for different throttle values (without any transient dynamics)"::

    T_eng(theta, w) = running * theta/100 * T_full(|w|)    engine map: the full-load (lug) curve
                                                           times the throttle demand theta [%]
    J_eng dw/dt = T_eng - T_load - b w                     (3.1) (speed_mode free only; b = 0 as printed)

- full-load curve ``T_full(n)``: linear interpolation between the points of ``engine.yaml``, held
  below the first point, 0 past the last (the governor's high-idle cut-off). Table I prints two of
  its points: rated power 275.9 kW at the rated 2100 r/min, maximum power 303.5 kW; section 4 b
  gives the maximum torque, 1525 Nm. The other points are chosen (a diesel lug curve's shape,
  marked in engine.yaml); :func:`pack` checks that the table gives the two Table I powers (0.1 %).
- power ``P = T_eng w`` [W]; full-load power ``T_full w`` [W] (what the generator's 25 % cap of
  plant_models/tractor/mechanism.py is taken of).
- start and stop (section 4, controller parameters): with ``enable`` set the engine fires once it
  turns at ``start_speed_rpm`` (600 r/min) or more, and stops (no torque) when it falls below
  ``stop_speed_rpm`` (590 r/min) or ``enable`` drops; in between it keeps its state (hysteresis).
  The latch is updated after each substep (:func:`post_step`). Idle is 800 r/min (section 3.1.5):
  the VCU's ICE speed PI holds it, the map has no governor of its own below high idle.
- no fuel model: the thesis has none ("due to unavailability of the fuel consumption details").

Units: ports in %, Nm, r/min, W; states and packed parameters SI (N m, rad/s).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numba import njit

from plant_models.compiled import CompiledModel, Kernels, index_order
from plant_models.integrators import FloatArray, kernel, ode3_substeps
from plant_models.tables import interp1
from rig.errors import ConfigError
from rig.model import Params, Port

RPM = math.pi / 30.0  # rad/s per r/min
#: how closely the full-load table must give Table I's rated and maximum power [relative]
POWER_CHECK_TOLERANCE = 1e-3

# states
X_SPEED = 0  # crankshaft speed w [rad/s] (free: integrated; imposed: copy of the input)
X_RUNNING = 1  # fired (1) or not (0), the start/stop latch
NX = 2

# inputs (port units)
U_THROTTLE = 0  # throttle demand theta [%], clamped to 0..100
U_ENABLE = 1  # run enable [0/1] (ICE_Enable): 0 cuts the fuel
U_SPEED = 2  # imposed crankshaft speed [r/min] (speed_mode imposed)
U_LOAD = 3  # load torque on the crankshaft [Nm] (speed_mode free), e.g. T_imp of eq 3.2
NU = 4

# outputs (port units)
Y_TORQUE = 0  # T_eng [Nm]
Y_SPEED = 1  # crankshaft speed [r/min]
Y_POWER = 2  # T_eng w [W]
Y_FULL_LOAD_TORQUE = 3  # T_full at this speed [Nm]
Y_FULL_LOAD_POWER = 4  # T_full w [W]
Y_RUNNING = 5  # [0/1]
Y_THROTTLE = 6  # throttle applied, 0..100 [%]
NY = 7

# packed parameters (SI)
P_INV_J = 0  # 1 / J_eng [1/(kg m^2)]
P_B = 1  # viscous damping [N m s/rad]
P_W_START = 2  # start speed [rad/s]
P_W_STOP = 3  # stop speed [rad/s]
P_FREE = 4  # 1 in speed_mode free
P_W0 = 5  # initial speed [rad/s]
P_H = 6  # substep [s]
P_NPTS = 7  # number of full-load points
P_TABLE = 8  # full-load speeds [rad/s] (NPTS), then torques [N m] (NPTS)
NP_FIXED = 8


def full_load_torque_at(speeds_rpm: list[float], torques_nm: list[float], n_rpm: float) -> float:
    """T_full [Nm] at n [r/min] from the table (the kernel's rule, for checks and reports)."""
    if n_rpm <= speeds_rpm[0]:
        return torques_nm[0]
    if n_rpm > speeds_rpm[-1]:
        return 0.0
    k = 0
    while n_rpm > speeds_rpm[k + 1]:
        k += 1
    f = (n_rpm - speeds_rpm[k]) / (speeds_rpm[k + 1] - speeds_rpm[k])
    return torques_nm[k] + f * (torques_nm[k + 1] - torques_nm[k])


def max_full_load_power_w(speeds_rpm: list[float], torques_nm: list[float]) -> tuple[float, float]:
    """(maximum of T_full w [W], its speed [r/min]) over the table: P = (a + b w) w on each segment
    is a parabola, so its maximum is at a point or at the vertex w = -a / 2b inside a segment."""
    best = (-math.inf, 0.0)
    for k in range(len(speeds_rpm) - 1):
        w0, w1 = speeds_rpm[k] * RPM, speeds_rpm[k + 1] * RPM
        t0, t1 = torques_nm[k], torques_nm[k + 1]
        b = (t1 - t0) / (w1 - w0)
        a = t0 - b * w0
        candidates = [w0, w1]
        if b < 0.0 and w0 < -a / (2.0 * b) < w1:
            candidates.append(-a / (2.0 * b))
        for w in candidates:
            pw = (a + b * w) * w
            if pw > best[0]:
                best = (pw, w / RPM)
    return best


def pack(params: Params) -> FloatArray:
    """The packed SI parameter vector ``p``; range and consistency checks with one-line errors."""
    o = params.origin
    speeds = params.vector("full_load_speed_rpm")
    torques = params.vector("full_load_torque_nm", length=len(speeds))
    if len(speeds) < 2:
        raise ConfigError(
            f'{o}: parameter "full_load_speed_rpm" must have at least 2 points, but got {len(speeds)}.'
        )
    for k in range(1, len(speeds)):
        if not speeds[k] > speeds[k - 1]:
            raise ConfigError(
                f'{o}: expected parameter "full_load_speed_rpm" strictly increasing, '
                f"but point {k} is {speeds[k]} after {speeds[k - 1]}."
            )
    if speeds[0] <= 0.0:
        raise ConfigError(
            f'{o}: expected parameter "full_load_speed_rpm" greater than 0 at point 0, but got {speeds[0]}.'
        )
    for k, t in enumerate(torques):
        if t < 0.0:
            raise ConfigError(
                f'{o}: expected parameter "full_load_torque_nm" greater than or equal to 0 at point {k}, '
                f"but got {t}."
            )
    n_start = params.number("start_speed_rpm", minimum=1.0)
    n_stop = params.number("stop_speed_rpm", minimum=0.0)
    n_idle = params.number("idle_speed_rpm", minimum=1.0)
    n_rated = params.number("rated_speed_rpm", minimum=1.0)
    p_rated = params.number("rated_power_kw", minimum=0.001)
    p_max = params.number("max_power_kw", minimum=0.001)
    if not n_stop < n_start:
        raise ConfigError(
            f'{o}: expected parameter "stop_speed_rpm" less than start_speed_rpm = {n_start}, '
            f"but got {n_stop}."
        )
    if not n_start <= n_idle < n_rated:
        raise ConfigError(
            f'{o}: expected parameter "idle_speed_rpm" from start_speed_rpm = {n_start} to below '
            f"rated_speed_rpm = {n_rated}, but got {n_idle}."
        )
    if not speeds[0] <= n_start:
        raise ConfigError(
            f'{o}: expected parameter "full_load_speed_rpm" to start at or below start_speed_rpm = '
            f"{n_start}, but got {speeds[0]}."
        )
    if not n_rated < speeds[-1]:
        raise ConfigError(
            f'{o}: expected parameter "full_load_speed_rpm" to end above rated_speed_rpm = {n_rated}, '
            f"but got {speeds[-1]}."
        )
    got = full_load_torque_at(speeds, torques, n_rated) * n_rated * RPM / 1000.0
    if abs(got - p_rated) > POWER_CHECK_TOLERANCE * p_rated:
        raise ConfigError(
            f"{o}: expected the full-load curve to give rated_power_kw = {p_rated} kW at rated_speed_rpm "
            f"= {n_rated} within {POWER_CHECK_TOLERANCE:.1%}, but got {got:.6g} kW."
        )
    got_max, at = max_full_load_power_w(speeds, torques)
    if abs(got_max / 1000.0 - p_max) > POWER_CHECK_TOLERANCE * p_max:
        raise ConfigError(
            f"{o}: expected the full-load curve's maximum power to be max_power_kw = {p_max} kW within "
            f"{POWER_CHECK_TOLERANCE:.1%}, but got {got_max / 1000.0:.6g} kW at {at:.6g} r/min."
        )
    j = params.number("crankshaft_inertia_kgm2", minimum=1e-6)
    b = params.number("damping_nm_s_per_rad", minimum=0.0)
    n0 = params.number("initial_speed_rpm", minimum=0.0)
    h = params.number("substep_s", minimum=1e-7, maximum=0.1)
    mode = params["speed_mode"]
    if mode not in ("imposed", "free"):
        raise ConfigError(f'{o}: parameter "speed_mode" must be "imposed" or "free", but got {mode!r}.')
    npts = len(speeds)
    p = np.zeros(NP_FIXED + 2 * npts)
    p[P_INV_J] = 1.0 / j
    p[P_B] = b
    p[P_W_START] = n_start * RPM
    p[P_W_STOP] = n_stop * RPM
    p[P_FREE] = 1.0 if mode == "free" else 0.0
    p[P_W0] = n0 * RPM
    p[P_H] = h
    p[P_NPTS] = npts
    p[P_TABLE : P_TABLE + npts] = np.asarray(speeds) * RPM
    p[P_TABLE + npts : P_TABLE + 2 * npts] = torques
    return p


@njit(cache=True)
def initial_state(p: Any) -> Any:  # pragma: no cover - compiled
    """x0: crankshaft at ``initial_speed_rpm``, not fired (post_step at reset fires it if it may)."""
    x = np.zeros(NX)
    x[X_SPEED] = p[P_W0]
    return x


@kernel(inline="always")
def full_load_torque(w: float, p: Any) -> float:  # pragma: no cover - compiled
    """T_full [N m] at w [rad/s] >= 0: the table, linear between points, held below the first
    point, 0 past the last."""
    n = int(p[P_NPTS])
    if w > p[P_TABLE + n - 1]:
        return 0.0
    return interp1(w, p[P_TABLE : P_TABLE + n], p[P_TABLE + n : P_TABLE + 2 * n])


@kernel(inline="always")
def throttle_fraction(u: Any) -> float:  # pragma: no cover - compiled
    """theta / 100, clamped to [0, 1]."""
    return float(min(max(u[U_THROTTLE], 0.0), 100.0) / 100.0)


@kernel(inline="always")
def crank_speed(x: Any, u: Any, p: Any) -> float:  # pragma: no cover - compiled
    """w [rad/s]: the state in free mode, the imposed input otherwise."""
    if p[P_FREE] > 0.5:
        return float(x[X_SPEED])
    return float(u[U_SPEED] * RPM)


@kernel(inline="always")
def engine_torque(w: float, running: float, u: Any, p: Any) -> float:  # pragma: no cover - compiled
    """T_eng [N m]: the full-load curve times the throttle while fired, else 0."""
    if running < 0.5 or w <= 0.0:
        return 0.0
    return float(throttle_fraction(u) * full_load_torque(w, p))


@kernel
def rhs(t: float, x: Any, u: Any, p: Any, dx: Any) -> None:  # pragma: no cover - compiled
    """dx/dt in place: eq (3.1) in free mode."""
    dx[X_RUNNING] = 0.0
    if p[P_FREE] > 0.5:
        w = x[X_SPEED]
        t_eng = engine_torque(w, x[X_RUNNING], u, p)
        dx[X_SPEED] = (t_eng - u[U_LOAD] - p[P_B] * w) * p[P_INV_J]  # (3.1) J dw/dt = T_eng - T_load
    else:
        dx[X_SPEED] = 0.0


@kernel
def post_step(t: float, x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    """After each substep: the imposed speed (or the free one held >= 0: a crankshaft does not turn
    backwards), then the start/stop latch."""
    w = crank_speed(x, u, p)
    if w < 0.0 and p[P_FREE] > 0.5:
        w = 0.0
    x[X_SPEED] = w
    if u[U_ENABLE] < 0.5 or w < p[P_W_STOP]:
        x[X_RUNNING] = 0.0  # stop below 590 r/min or fuel cut
    elif w >= p[P_W_START]:
        x[X_RUNNING] = 1.0  # fires at 600 r/min


@kernel
def outputs(t: float, x: Any, u: Any, p: Any, y: Any) -> None:  # pragma: no cover - compiled
    """Outputs in place (see ``Y_*``)."""
    w = crank_speed(x, u, p)
    if w < 0.0 and p[P_FREE] > 0.5:
        w = 0.0
    t_eng = engine_torque(w, x[X_RUNNING], u, p)
    t_full = full_load_torque(abs(w), p)
    y[Y_TORQUE] = t_eng
    y[Y_SPEED] = w / RPM
    y[Y_POWER] = t_eng * w
    y[Y_FULL_LOAD_TORQUE] = t_full
    y[Y_FULL_LOAD_POWER] = t_full * abs(w)
    y[Y_RUNNING] = x[X_RUNNING]
    y[Y_THROTTLE] = throttle_fraction(u) * 100.0


@kernel
def advance(
    t: float, x: Any, u: Any, p: Any, h: float, n: int, w: Any
) -> float:  # pragma: no cover - compiled
    """:func:`post_step`, then n x (ODE3 substep of h [s] + :func:`post_step`); returns the end time."""
    post_step(t, x, u, p)
    return ode3_substeps(rhs, post_step, t, x, u, p, h, n, w)


INPUT_INDEX = {"throttle_pct": U_THROTTLE, "enable": U_ENABLE, "speed_rpm": U_SPEED, "load_torque_nm": U_LOAD}
OUTPUT_INDEX = {
    "torque_nm": Y_TORQUE,
    "speed_rpm": Y_SPEED,
    "power_w": Y_POWER,
    "full_load_torque_nm": Y_FULL_LOAD_TORQUE,
    "full_load_power_w": Y_FULL_LOAD_POWER,
    "running": Y_RUNNING,
    "throttle_pct": Y_THROTTLE,
}


class Engine(CompiledModel):
    """The tractor's diesel engine (seed 004 sec. 3.3, eq 3.1, Table I): lug curve x throttle.

    In ``speed_mode: imposed`` the crankshaft turns at ``speed_rpm`` (the driveline's); in ``free``
    it integrates J dw/dt = T_eng - T_load from ``initial_speed_rpm``.
    """

    INPUTS: ClassVar[dict[str, Port]] = {
        "throttle_pct": Port("%", 0.0, "throttle demand theta, 0 closed .. 100 full load (clamped)"),
        "enable": Port("0/1", 1.0, "run enable (ICE_Enable): 0 cuts the fuel, the engine stops"),
        "speed_rpm": Port("r/min", 0.0, "crankshaft speed imposed by the driveline (speed_mode imposed)"),
        "load_torque_nm": Port("Nm", 0.0, "load torque on the crankshaft (speed_mode free), e.g. T_imp"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "torque_nm": Port("Nm", 0.0, "engine torque T_eng = throttle x T_full while fired (eq 3.1)"),
        "speed_rpm": Port("r/min", 0.0, "crankshaft speed"),
        "power_w": Port("W", 0.0, "T_eng w"),
        "full_load_torque_nm": Port("Nm", 0.0, "full-load (lug curve) torque at this speed"),
        "full_load_power_w": Port("W", 0.0, "full-load power at this speed (the generator cap's base)"),
        "running": Port("0/1", 0.0, "fired: on at 600 r/min with enable, off below 590 r/min"),
        "throttle_pct": Port("%", 0.0, "throttle applied, clamped to 0..100"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("engine.yaml")

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    POST_STEP_ON_RESET = True
    INPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(INPUT_INDEX)
    OUTPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(OUTPUT_INDEX)
    STATE_NAMES: ClassVar[tuple[str, ...]] = ("speed_radps", "running")

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_H])
