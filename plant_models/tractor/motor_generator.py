"""Motor/generator of the tractor: the servomotor of seed 004 section 3.2.1 in torque-control mode.

The thesis uses Simscape's servomotor block: "the motor's permissible range of torques and speeds
is defined by a torque-speed envelope, and the output torque is assumed to track the torque
reference demand Tr with time constant Tc"::

    T_ref = clamp(T_demand, -T_env(|n|), +T_env(|n|))     envelope: the printed LUT, linear interpolation
    Tc dT/dt = T_ref - T                                   Tc = 0.02 * 2 / 1.5 s
    J dw/dt = T - b w - T_load                             (speed_mode free only)

- envelope ``T_env(n)``: speed [0 1200 2000 3000 4000 5000 6000 6500 10000] r/min, torque
  [400 400 225 150 100 80 70 0 0] Nm, linear between points, held beyond the last; symmetric in
  the sign of speed, and it limits both signs of torque (motoring and generating: one machine is
  both, section 3.1.6). No torque at or above ``speed_limit_rpm`` (6500 r/min, section 3.1.4).
- the lagged torque is clamped to the envelope after each substep (:func:`post_step`), so a speed
  that rises into a lower part of the envelope cuts the torque at once, as the block's limit does.
- electrical power (DC side, positive drawn from the supply): ``T w / eta`` motoring, ``T w eta``
  generating, eta = 91 % (the only loss figure the thesis prints).
- the voltage domain of the thesis' PI blocks (Figs 3.6, 3.9): speed as a signal of
  100 V / 6500 r/min (``speed_signal_v``), torque as 100 V / 400 Nm (``torque_reference_v``; the
  controllers' 400/100 conversion back to Nm is its inverse). The plant itself works in Nm.

Units: ports in Nm, r/min, W, V; states and packed parameters SI (N m, rad/s).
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

# states
X_TORQUE = 0  # output torque T, tracking the limited reference [N m]
X_SPEED = 1  # rotor speed w [rad/s] (free: integrated; imposed: copy of the input)
NX = 2

# inputs (port units)
U_TORQUE_DEMAND = 0  # torque demand T_r [Nm], positive = motoring in the positive speed direction
U_SPEED = 1  # imposed shaft speed [r/min] (speed_mode imposed)
U_LOAD = 2  # load torque on the rotor [Nm] (speed_mode free)
NU = 3

# outputs (port units)
Y_TORQUE = 0  # output torque T [Nm]
Y_SPEED = 1  # rotor speed [r/min]
Y_TORQUE_AVAILABLE = 2  # envelope torque at this speed [Nm], >= 0
Y_TORQUE_REFERENCE = 3  # demand clamped to the envelope [Nm]
Y_MECHANICAL_POWER = 4  # T w [W]
Y_ELECTRICAL_POWER = 5  # DC-side power [W], < 0 when generating
Y_SPEED_SIGNAL_V = 6  # speed in the controllers' voltage domain, 100 V / 6500 r/min [V]
Y_TORQUE_REFERENCE_V = 7  # limited torque reference in the voltage domain, 100 V / 400 Nm [V]
NY = 8

# packed parameters (SI)
P_INV_TC = 0  # 1 / Tc [1/s]
P_INV_J = 1  # 1 / J [1/(kg m^2)]
P_B = 2  # viscous damping [N m s/rad]
P_ETA = 3  # efficiency (0, 1]
P_W_LIMIT = 4  # speed limit [rad/s]
P_V_PER_RADPS = 5  # speed signal [V per rad/s]
P_V_PER_NM = 6  # torque signal [V per N m]
P_FREE = 7  # 1 in speed_mode free
P_W0 = 8  # initial speed [rad/s]
P_H = 9  # substep [s]
P_NPTS = 10  # number of envelope points
P_TABLE = 11  # envelope speeds [rad/s] (NPTS), then torques [N m] (NPTS)
NP_FIXED = 11


def pack(params: Params) -> FloatArray:
    """The packed SI parameter vector ``p``; range and consistency checks with one-line errors."""
    o = params.origin
    speeds = params.vector("envelope_speed_rpm")
    torques = params.vector("envelope_torque_nm", length=len(speeds))
    if len(speeds) < 2:
        raise ConfigError(
            f'{o}: parameter "envelope_speed_rpm" must have at least 2 points, but got {len(speeds)}.'
        )
    if speeds[0] != 0.0:
        raise ConfigError(
            f'{o}: expected parameter "envelope_speed_rpm" to start at 0 r/min, but got {speeds[0]}.'
        )
    for k in range(1, len(speeds)):
        if not speeds[k] > speeds[k - 1]:
            raise ConfigError(
                f'{o}: expected parameter "envelope_speed_rpm" strictly increasing, '
                f"but point {k} is {speeds[k]} after {speeds[k - 1]}."
            )
    for k, t in enumerate(torques):
        if t < 0.0:
            raise ConfigError(
                f'{o}: expected parameter "envelope_torque_nm" greater than or equal to 0 at point {k}, '
                f"but got {t}."
            )
    tc = params.number("torque_time_constant_s", minimum=1e-6)
    j = params.number("rotor_inertia_kgm2", minimum=1e-6)
    b = params.number("damping_nm_s_per_rad", minimum=0.0)
    eta = params.number("efficiency_pct", minimum=1.0, maximum=100.0)
    n_lim = params.number("speed_limit_rpm", minimum=1.0)
    n_fs = params.number("speed_signal_full_scale_rpm", minimum=1.0)
    v_fs = params.number("signal_full_scale_v", minimum=1e-3)
    t_fs = params.number("torque_full_scale_nm", minimum=1e-3)
    n0 = params.number("initial_speed_rpm")
    h = params.number("substep_s", minimum=1e-7, maximum=0.1)
    mode = params["speed_mode"]
    if mode not in ("imposed", "free"):
        raise ConfigError(f'{o}: parameter "speed_mode" must be "imposed" or "free", but got {mode!r}.')
    if h > tc / 4.0:
        raise ConfigError(
            f'{o}: expected parameter "substep_s" <= torque_time_constant_s / 4 = {tc / 4.0:g} s, '
            f"but got {h}."
        )
    npts = len(speeds)
    p = np.zeros(NP_FIXED + 2 * npts)
    p[P_INV_TC] = 1.0 / tc
    p[P_INV_J] = 1.0 / j
    p[P_B] = b
    p[P_ETA] = eta / 100.0
    p[P_W_LIMIT] = n_lim * RPM
    p[P_V_PER_RADPS] = v_fs / (n_fs * RPM)
    p[P_V_PER_NM] = v_fs / t_fs
    p[P_FREE] = 1.0 if mode == "free" else 0.0
    p[P_W0] = n0 * RPM
    p[P_H] = h
    p[P_NPTS] = npts
    p[P_TABLE : P_TABLE + npts] = np.asarray(speeds) * RPM
    p[P_TABLE + npts : P_TABLE + 2 * npts] = torques
    return p


@njit(cache=True)
def initial_state(p: Any) -> Any:  # pragma: no cover - compiled
    """x0: no torque, rotor at ``initial_speed_rpm``."""
    x = np.zeros(NX)
    x[X_SPEED] = p[P_W0]
    return x


@kernel(inline="always")
def envelope_torque(w_abs: float, p: Any) -> float:  # pragma: no cover - compiled
    """T_env [N m] at |w| [rad/s]: the printed LUT, linear between points, held past the last point;
    0 at and above the speed limit."""
    if w_abs >= p[P_W_LIMIT]:
        return 0.0
    n = int(p[P_NPTS])
    return interp1(w_abs, p[P_TABLE : P_TABLE + n], p[P_TABLE + n : P_TABLE + 2 * n])


@kernel(inline="always")
def torque_reference(demand: float, w: float, p: Any) -> float:  # pragma: no cover - compiled
    """The demand [N m] clamped to +-T_env(|w|), both directions."""
    lim = envelope_torque(abs(w), p)
    return float(min(max(demand, -lim), lim))


@kernel(inline="always")
def electrical_power(torque: float, w: float, p: Any) -> float:  # pragma: no cover - compiled
    """DC-side power [W] for torque [N m] at w [rad/s]: T w / eta motoring, T w eta generating."""
    pm = torque * w
    if pm >= 0.0:
        return float(pm / p[P_ETA])
    return float(pm * p[P_ETA])


@kernel(inline="always")
def rotor_speed(x: Any, u: Any, p: Any) -> float:  # pragma: no cover - compiled
    """w [rad/s]: the state in free mode, the imposed input otherwise."""
    if p[P_FREE] > 0.5:
        return float(x[X_SPEED])
    return float(u[U_SPEED] * RPM)


@kernel
def rhs(t: float, x: Any, u: Any, p: Any, dx: Any) -> None:  # pragma: no cover - compiled
    """dx/dt in place: the torque lag and, in free mode, the rotor."""
    w = rotor_speed(x, u, p)
    t_ref = torque_reference(u[U_TORQUE_DEMAND], w, p)
    dx[X_TORQUE] = (t_ref - x[X_TORQUE]) * p[P_INV_TC]  # Tc dT/dt = T_ref - T
    if p[P_FREE] > 0.5:
        dx[X_SPEED] = (x[X_TORQUE] - p[P_B] * w - u[U_LOAD]) * p[P_INV_J]  # J dw/dt = T - b w - T_load
    else:
        dx[X_SPEED] = 0.0


@kernel
def post_step(t: float, x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    """After each substep: the imposed speed, and the torque kept inside the envelope at this speed."""
    w = rotor_speed(x, u, p)
    x[X_SPEED] = w
    lim = envelope_torque(abs(w), p)
    x[X_TORQUE] = min(max(x[X_TORQUE], -lim), lim)


@kernel
def outputs(t: float, x: Any, u: Any, p: Any, y: Any) -> None:  # pragma: no cover - compiled
    """Outputs in place (see ``Y_*``)."""
    w = rotor_speed(x, u, p)
    torque = x[X_TORQUE]
    ref = torque_reference(u[U_TORQUE_DEMAND], w, p)
    y[Y_TORQUE] = torque
    y[Y_SPEED] = w / RPM
    y[Y_TORQUE_AVAILABLE] = envelope_torque(abs(w), p)
    y[Y_TORQUE_REFERENCE] = ref
    y[Y_MECHANICAL_POWER] = torque * w
    y[Y_ELECTRICAL_POWER] = electrical_power(torque, w, p)
    y[Y_SPEED_SIGNAL_V] = w * p[P_V_PER_RADPS]
    y[Y_TORQUE_REFERENCE_V] = ref * p[P_V_PER_NM]


@kernel
def advance(
    t: float, x: Any, u: Any, p: Any, h: float, n: int, w: Any
) -> float:  # pragma: no cover - compiled
    """:func:`post_step`, then n x (ODE3 substep of h [s] + :func:`post_step`); returns the end time."""
    post_step(t, x, u, p)
    return ode3_substeps(rhs, post_step, t, x, u, p, h, n, w)


INPUT_INDEX = {"torque_demand_nm": U_TORQUE_DEMAND, "speed_rpm": U_SPEED, "load_torque_nm": U_LOAD}
OUTPUT_INDEX = {
    "torque_nm": Y_TORQUE,
    "speed_rpm": Y_SPEED,
    "torque_available_nm": Y_TORQUE_AVAILABLE,
    "torque_reference_nm": Y_TORQUE_REFERENCE,
    "mechanical_power_w": Y_MECHANICAL_POWER,
    "electrical_power_w": Y_ELECTRICAL_POWER,
    "speed_signal_v": Y_SPEED_SIGNAL_V,
    "torque_reference_v": Y_TORQUE_REFERENCE_V,
}


class MotorGenerator(CompiledModel):
    """The tractor's motor/generator (seed 004 sec. 3.2.1): envelope-limited torque with lag Tc.

    In ``speed_mode: imposed`` the rotor turns at ``speed_rpm`` (the driveline's); in ``free`` it
    integrates J dw/dt = T - b w - T_load from ``initial_speed_rpm``.
    """

    INPUTS: ClassVar[dict[str, Port]] = {
        "torque_demand_nm": Port("Nm", 0.0, "torque demand Tr (motor or generator), + = motoring forward"),
        "speed_rpm": Port("r/min", 0.0, "shaft speed imposed by the driveline (speed_mode imposed)"),
        "load_torque_nm": Port("Nm", 0.0, "load torque on the rotor (speed_mode free)"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "torque_nm": Port("Nm", 0.0, "output torque T, tracking the limited demand with time constant Tc"),
        "speed_rpm": Port("r/min", 0.0, "rotor speed"),
        "torque_available_nm": Port("Nm", 400.0, "envelope torque at this speed (>= 0, either sign)"),
        "torque_reference_nm": Port("Nm", 0.0, "torque demand clamped to the envelope"),
        "mechanical_power_w": Port("W", 0.0, "T w, negative when generating"),
        "electrical_power_w": Port("W", 0.0, "DC-side power at 91 % efficiency, negative when generating"),
        "speed_signal_v": Port("V", 0.0, "speed in the controllers' voltage domain, 100 V at 6500 r/min"),
        "torque_reference_v": Port("V", 0.0, "limited torque reference in volts, 100 V at 400 Nm"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("motor_generator.yaml")

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    POST_STEP_ON_RESET = True
    INPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(INPUT_INDEX)
    OUTPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(OUTPUT_INDEX)
    STATE_NAMES: ClassVar[tuple[str, ...]] = ("torque_nm", "speed_radps")

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_H])
