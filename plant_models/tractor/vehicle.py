"""Longitudinal vehicle dynamics of the tractor: seed 004 section 3.7, eqs (3.9)-(3.16), Table II.

"The friction coefficient at each tire-ground contact is constant, and the same for all tires and
the vehicle weight is equally distributed in all tires"::

    (m + m_r) dV/dt = F_traction - F_load - F_brake - F_drawbar       (3.9), m_r: the driveline's
                                                                     inertia reflected (coupled use)
    F_traction = mu_r / R_wheel T_out                                 (3.10) T_out after the final drive
    F_load     = F_roadload + F_gravity                               (3.11)
    F_roadload = F_roll + F_drag + F_damp                             (3.12)
    F_roll     = mu_f m g cos(beta pi / 180)                          (3.13) opposing the motion
    F_drag     = alpha V^2 sgn(V)                                     (3.14)
    F_gravity  = m g sin(beta pi / 180)                               (3.15) beta in degrees, + uphill
    F_damp     = b_w V / R_wheel                                      (3.16) as printed

- brake (Fig 3.27): ``F_brake = brake_pct / 100 x max_brake_force_kn`` (the maximum is chosen:
  the thesis prints none), opposing the motion;
- drawbar load: a load car or dynamometer pulling back on the drawbar, ``drawbar_load_kn`` >= 0
  (negative values count as 0), opposing the motion as the load car's brakes do;
- rolling resistance, brake and drawbar load are Coulomb forces: at standstill they hold the
  vehicle up to their sum (stiction), so a braked tractor on a grade stands still and a load car
  does not pull a standing tractor backwards. The direction state remembers the sign of V; when V
  crosses zero in a substep and the other forces cannot overcome that sum, V is set to 0
  (:func:`post_step`).
- drawbar pull (section 5, ``DP = T x R / r - RR``): the tractive force (3.10) minus the rolling
  resistance (3.13), ``DP = F_traction - mu_f m g cos(beta)``; with ``rolling_coefficient`` = C / 1000
  this is the thesis' RR = GVW C / 1000. Negative when the tractor is pushed.

Units: ports in Nm, %, deg, kN, km/h, N, r/min; states and packed parameters SI.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numba import njit

from plant_models.compiled import CompiledModel, Kernels, index_order
from plant_models.integrators import FloatArray, kernel, ode3_substeps
from rig.model import Params, Port

KMH = 3.6  # km/h per m/s
RPM = 30.0 / math.pi  # r/min per rad/s

# states
X_SPEED = 0  # vehicle speed V [m/s]
X_DIRECTION = 1  # sign of V at the last substep: +1, -1, or 0 standing (stiction) [-]
NX = 2

# inputs (port units)
U_AXLE_TORQUE = 0  # T_out after the final drive [Nm]
U_BRAKE = 1  # brake demand [%], clamped to 0..100
U_GRADE = 2  # road slope beta [deg], + uphill
U_DRAWBAR_LOAD = 3  # load car force on the drawbar [kN], >= 0 (pulling back)
U_REFLECTED_MASS = 4  # driveline inertia reflected to the wheels [kg] (coupled use), >= 0
NU = 5

# outputs (port units)
Y_SPEED_KMH = 0  # V [km/h]
Y_SPEED_MPS = 1  # V [m/s]
Y_WHEEL_SPEED = 2  # V / R_wheel [r/min]
Y_ACCELERATION = 3  # dV/dt [m/s^2]
Y_TRACTION = 4  # F_traction (3.10) [N]
Y_ROLL = 5  # F_roll (3.13), signed against the motion [N]
Y_DRAG = 6  # F_drag (3.14) [N]
Y_DAMP = 7  # F_damp (3.16) [N]
Y_GRAVITY = 8  # F_gravity (3.15) [N]
Y_BRAKE = 9  # brake force, signed against the motion [N]
Y_DRAWBAR_LOAD = 10  # drawbar load force applied, signed against the motion [N]
Y_DRAWBAR_PULL = 11  # DP = F_traction - mu_f m g cos(beta) [kN]
NY = 12

# packed parameters (SI)
P_MASS = 0  # m [kg]
P_ALPHA = 1  # drag coefficient [N/(m/s)^2]
P_BW = 2  # bearing damping [N m s/rad]
P_R = 3  # wheel radius [m]
P_MU_F = 4  # rolling friction coefficient [-]
P_G = 5  # gravity [m/s^2]
P_MU_R = 6  # traction coefficient [-]
P_BRAKE_MAX = 7  # maximum brake force [N]
P_V0 = 8  # initial speed [m/s]
P_H = 9  # substep [s]
NP = 10


def pack(params: Params) -> FloatArray:
    """The packed SI parameter vector ``p``; range checks with one-line errors."""
    p = np.zeros(NP)
    p[P_MASS] = params.number("mass_kg", minimum=1.0, maximum=1e6)
    p[P_ALPHA] = params.number("drag_coefficient_n_per_mps2", minimum=0.0)
    p[P_BW] = params.number("bearing_damping_nms_per_rad", minimum=0.0)
    p[P_R] = params.number("wheel_radius_m", minimum=0.01, maximum=10.0)
    p[P_MU_F] = params.number("rolling_coefficient", minimum=0.0, maximum=1.0)
    p[P_G] = params.number("gravity_mps2", minimum=0.0, maximum=100.0)
    p[P_MU_R] = params.number("traction_coefficient", minimum=0.0, maximum=2.0)
    p[P_BRAKE_MAX] = 1000.0 * params.number("max_brake_force_kn", minimum=0.0)
    p[P_V0] = params.number("initial_speed_kmh", minimum=-100.0, maximum=200.0) / KMH
    p[P_H] = params.number("substep_s", minimum=1e-6, maximum=0.1)
    return p


@njit(cache=True)
def initial_state(p: Any) -> Any:  # pragma: no cover - compiled
    """x0: at ``initial_speed_kmh``, its direction (0 standing)."""
    x = np.zeros(NX)
    x[X_SPEED] = p[P_V0]
    x[X_DIRECTION] = np.sign(p[P_V0])
    return x


@kernel(inline="always")
def slope(u: Any) -> float:  # pragma: no cover - compiled
    """beta [rad] from the grade input in degrees (3.13, 3.15)."""
    return float(u[U_GRADE] * math.pi / 180.0)


@kernel(inline="always")
def traction_force(u: Any, p: Any) -> float:  # pragma: no cover - compiled
    """F_traction [N], eq (3.10)."""
    return float(p[P_MU_R] / p[P_R] * u[U_AXLE_TORQUE])  # (3.10)


@kernel(inline="always")
def rolling_force(u: Any, p: Any) -> float:  # pragma: no cover - compiled
    """|F_roll| [N], eq (3.13): the rolling resistance's magnitude (the thesis' RR)."""
    return float(p[P_MU_F] * p[P_MASS] * p[P_G] * math.cos(slope(u)))  # (3.13)


@kernel(inline="always")
def coulomb_force(u: Any, p: Any) -> float:  # pragma: no cover - compiled
    """Sum of the forces that oppose the motion and hold a standing vehicle [N], >= 0: rolling
    resistance, brake, drawbar load."""
    brake = min(max(u[U_BRAKE], 0.0), 100.0) * 0.01 * p[P_BRAKE_MAX]
    load = max(u[U_DRAWBAR_LOAD], 0.0) * 1000.0
    return float(abs(rolling_force(u, p)) + brake + load)


@kernel(inline="always")
def drive_force(v: float, u: Any, p: Any) -> float:  # pragma: no cover - compiled
    """The forces other than the Coulomb ones [N]: traction - drag - damping - gravity."""
    f_drag = p[P_ALPHA] * v * abs(v)  # (3.14) alpha V^2 sgn(V)
    f_damp = p[P_BW] * v / p[P_R]  # (3.16)
    f_grav = p[P_MASS] * p[P_G] * math.sin(slope(u))  # (3.15)
    return float(traction_force(u, p) - f_drag - f_damp - f_grav)


@kernel(inline="always")
def friction(v: float, f_drive: float, f_c: float) -> float:  # pragma: no cover - compiled
    """The Coulomb forces' resultant [N] against the motion; at V = 0 as much as holds the vehicle."""
    if v > 0.0:
        return f_c
    if v < 0.0:
        return -f_c
    return float(min(max(f_drive, -f_c), f_c))


@kernel(inline="always")
def acceleration(v: float, u: Any, p: Any) -> float:  # pragma: no cover - compiled
    """dV/dt [m/s^2], eq (3.9) with the reflected driveline mass."""
    f_drive = drive_force(v, u, p)
    f_fric = friction(v, f_drive, coulomb_force(u, p))
    return float((f_drive - f_fric) / (p[P_MASS] + max(u[U_REFLECTED_MASS], 0.0)))  # (3.9)


@kernel
def rhs(t: float, x: Any, u: Any, p: Any, dx: Any) -> None:  # pragma: no cover - compiled
    """dx/dt in place: eq (3.9)."""
    dx[X_SPEED] = acceleration(x[X_SPEED], u, p)
    dx[X_DIRECTION] = 0.0


@kernel
def post_step(t: float, x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    """After each substep: stiction. A speed that reached or crossed 0 stays 0 unless the other
    forces overcome the Coulomb ones; the direction state follows the speed's sign."""
    v = x[X_SPEED]
    d = x[X_DIRECTION]
    s = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
    if d != 0.0 and s != d and abs(drive_force(0.0, u, p)) <= coulomb_force(u, p):
        x[X_SPEED] = 0.0
        s = 0.0
    x[X_DIRECTION] = s


@kernel
def outputs(t: float, x: Any, u: Any, p: Any, y: Any) -> None:  # pragma: no cover - compiled
    """Outputs in place (see ``Y_*``)."""
    v = x[X_SPEED]
    s = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
    f_tr = traction_force(u, p)
    f_roll = rolling_force(u, p)
    f_drive = drive_force(v, u, p)
    f_c = coulomb_force(u, p)
    f_fric = friction(v, f_drive, f_c)
    brake = min(max(u[U_BRAKE], 0.0), 100.0) * 0.01 * p[P_BRAKE_MAX]
    load = max(u[U_DRAWBAR_LOAD], 0.0) * 1000.0
    # standing: the Coulomb forces share what holds the vehicle, in proportion
    share = s if s != 0.0 else (f_fric / f_c if f_c > 0.0 else 0.0)
    y[Y_SPEED_KMH] = v * KMH
    y[Y_SPEED_MPS] = v
    y[Y_WHEEL_SPEED] = v / p[P_R] * RPM
    y[Y_ACCELERATION] = (f_drive - f_fric) / (p[P_MASS] + max(u[U_REFLECTED_MASS], 0.0))
    y[Y_TRACTION] = f_tr
    y[Y_ROLL] = share * f_roll
    y[Y_DRAG] = p[P_ALPHA] * v * abs(v)
    y[Y_DAMP] = p[P_BW] * v / p[P_R]
    y[Y_GRAVITY] = p[P_MASS] * p[P_G] * math.sin(slope(u))
    y[Y_BRAKE] = share * brake
    y[Y_DRAWBAR_LOAD] = share * load
    y[Y_DRAWBAR_PULL] = (f_tr - f_roll) / 1000.0  # sec. 5: DP = T R / r - RR


@kernel
def advance(
    t: float, x: Any, u: Any, p: Any, h: float, n: int, w: Any
) -> float:  # pragma: no cover - compiled
    """n x (ODE3 substep of h [s] + :func:`post_step`); returns the end time."""
    return ode3_substeps(rhs, post_step, t, x, u, p, h, n, w)


INPUT_INDEX = {
    "axle_torque_nm": U_AXLE_TORQUE,
    "brake_pct": U_BRAKE,
    "grade_deg": U_GRADE,
    "drawbar_load_kn": U_DRAWBAR_LOAD,
    "reflected_mass_kg": U_REFLECTED_MASS,
}
OUTPUT_INDEX = {
    "speed_kmh": Y_SPEED_KMH,
    "speed_mps": Y_SPEED_MPS,
    "wheel_speed_rpm": Y_WHEEL_SPEED,
    "acceleration_mps2": Y_ACCELERATION,
    "traction_force_n": Y_TRACTION,
    "rolling_force_n": Y_ROLL,
    "drag_force_n": Y_DRAG,
    "damping_force_n": Y_DAMP,
    "gravity_force_n": Y_GRAVITY,
    "brake_force_n": Y_BRAKE,
    "drawbar_load_force_n": Y_DRAWBAR_LOAD,
    "drawbar_pull_kn": Y_DRAWBAR_PULL,
}


class Vehicle(CompiledModel):
    """The tractor's longitudinal dynamics (seed 004 sec. 3.7, eqs 3.9-3.16, Table II), brake,
    drawbar load and drawbar pull (sec. 5)."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "axle_torque_nm": Port("Nm", 0.0, "T_out after the final drive (eq 3.10)"),
        "brake_pct": Port("%", 0.0, "brake demand, 0 released .. 100 max_brake_force_kn (Fig 3.27)"),
        "grade_deg": Port("deg", 0.0, "road slope beta, positive uphill (eqs 3.13, 3.15)"),
        "drawbar_load_kn": Port("kN", 0.0, "load car / dynamometer force pulling back on the drawbar"),
        "reflected_mass_kg": Port("kg", 0.0, "driveline inertia reflected to the wheels (coupled use)"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "speed_kmh": Port("km/h", 0.0, "vehicle speed V, negative backwards"),
        "speed_mps": Port("m/s", 0.0, "vehicle speed V"),
        "wheel_speed_rpm": Port("r/min", 0.0, "wheel speed V / R_wheel"),
        "acceleration_mps2": Port("m/s^2", 0.0, "dV/dt (eq 3.9)"),
        "traction_force_n": Port("N", 0.0, "F_traction = mu_r T_out / R_wheel (eq 3.10)"),
        "rolling_force_n": Port("N", 0.0, "F_roll (eq 3.13), signed against the motion"),
        "drag_force_n": Port("N", 0.0, "F_drag = alpha V^2 sgn(V) (eq 3.14)"),
        "damping_force_n": Port("N", 0.0, "F_damp = b_w V / R_wheel (eq 3.16)"),
        "gravity_force_n": Port("N", 0.0, "F_gravity = m g sin(beta) (eq 3.15)"),
        "brake_force_n": Port("N", 0.0, "brake force, signed against the motion"),
        "drawbar_load_force_n": Port("N", 0.0, "drawbar load applied, signed against the motion"),
        "drawbar_pull_kn": Port("kN", 0.0, "DP = F_traction - rolling resistance (sec. 5)"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("vehicle.yaml")

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    INPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(INPUT_INDEX)
    OUTPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(OUTPUT_INDEX)
    STATE_NAMES: ClassVar[tuple[str, ...]] = ("speed_mps", "direction")

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_H])
