"""5-speed automatic transmission of the tractor with shift logic and final drive: seed 004 section 3.6.

An ideal gear ratio device ("the planetary gear set is assumed to shift to the desired gear
instantaneously"; no inertia, no stiffness, no losses)::

    T_out = Np T_turb                      (3.5)
    w_out = w_turb / Np                    (3.6)
    Np(-1, 0, 1, 2, 3, 4, 5) = {5, 0, 5, 2.5, 1.5, 1.0, 0.5}              (3.7)
    T_axle = i_fd T_out,  w_axle = w_out / i_fd                           final drive

Reverse (gear -1) has Np = 5 and turns the output the other way (T_out = -5 T_turb); neutral
(gear 0) transmits no torque and the output turns freely (``output_speed_rpm`` 0: the driveline
takes it from the wheels; :func:`input_speed` maps an output speed back to the turbine).

Shift logic (evaluated every ``substep_s``, 10 ms, in :func:`post_step`): ``selector`` R / N / D
(-1 / 0 / 1); in D the gear follows the vehicle speed v and the throttle demand theta (0..1):

    up(g)   = U(g) (f0 + (1 - f0) theta)                 g = 1..4, U the printed up thresholds (3.8)
    down(g) = min(D(g), up(g - 1) - band)                g = 2..5, D the printed down thresholds (3.8)
    v > up(g): g + 1;   v < down(g): g - 1               (repeated: ideal shifts reach the gear at once)

``band`` (shift_hysteresis_kph) > 0 makes down(g) < up(g - 1) always, so a speed at or around a
threshold cannot make the gears alternate (transmission.yaml says why the printed D need the cap).
Selector changes act at once (no interlock against R at speed: the VCU's business).

Shift-busyness control (the rig's TCU; the shifts themselves stay ideal, only the decision changes):

- theta is the throttle demand low-pass filtered, ``theta' = (theta_in - theta) / tau`` (implicit Euler
  per substep; the filter starts at the first demand it reads), so a throttle that moves after a
  shift (the VCU's speed loop answering the new ratio) moves the thresholds only slowly;
- dwell: after a shift no shift in the other direction for ``shift_dwell_s`` (successive shifts in
  the same direction, a kick-down or an acceleration through the gears, stay allowed);
- upshift inhibit under load (``load_inhibit`` input 1; the standalone default 0 disables it): at
  theta >= ``upshift_inhibit_throttle_pct`` no upshift while the vehicle acceleration a (input
  ``vehicle_accel_mps2``) is below ``upshift_inhibit_accel_mps2``; and a downshift taken there while
  a is below it (a load downshift: the gear above could not hold the speed, deceleration a_dn) holds
  the lower gear: no upshift until theta falls below the threshold, or until the load has fallen by
  more than that gear's deficit, ``a_dn + (a - a_ref) >= upshift_inhibit_accel_mps2``, a_ref the
  acceleration in the lower gear when the dwell ended (the upshift back would now accelerate).

Units: ports in Nm, r/min, km/h, %, m/s^2; the states the gear number and the busyness memory (``X_*``);
packed parameters SI except the shift speeds (km/h, as compared with the km/h input)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numba import njit

from plant_models.compiled import CompiledModel, Kernels, index_order
from plant_models.integrators import FloatArray, kernel
from rig.errors import ConfigError
from rig.model import Params, Port

GEARS = (-1, 0, 1, 2, 3, 4, 5)  # the gear numbers of eqs 3.7-3.8, in table order
TOP_GEAR = 5

# states
X_GEAR = 0  # engaged gear, -1..5 (a float holding an integer)
X_THROTTLE = 1  # filtered throttle demand theta [0..1]; < 0 before the first evaluation
X_SINCE_SHIFT = 2  # time since the last shift in D [s]
X_LAST_SHIFT = 3  # direction of the last shift in D: 1 up, -1 down, 0 none since D engaged [-]
X_HOLD = 4  # load hold (no upshift after a load downshift): 0 none, 1 held, 2 held and a_ref taken [-]
X_HOLD_DECEL = 5  # a_dn, the acceleration before the load downshift [m/s^2]
X_HOLD_REF = 6  # a_ref, the acceleration when the dwell after it ended [m/s^2]
NX = 7

NO_SHIFT_S = 1.0e9  # X_SINCE_SHIFT when no shift has been made: every dwell has ended

# inputs (port units)
U_TURBINE_TORQUE = 0  # T_turb [Nm]
U_TURBINE_SPEED = 1  # w_turb [r/min]
U_VEHICLE_SPEED = 2  # v [km/h], for the shift logic
U_THROTTLE = 3  # throttle demand [%]
U_SELECTOR = 4  # -1 reverse, 0 neutral, 1 drive [-]
U_ACCEL = 5  # vehicle acceleration a [m/s^2], for the upshift inhibit
U_LOAD_INHIBIT = 6  # 1 enables the upshift inhibit under load, 0 disables it [-]
NU = 7

# outputs (port units)
Y_GEAR = 0  # [-]
Y_GEAR_RATIO = 1  # Np of eq 3.7 [-], >= 0
Y_OUTPUT_TORQUE = 2  # T_out (3.5) [Nm]
Y_OUTPUT_SPEED = 3  # w_out (3.6) [r/min]
Y_AXLE_TORQUE = 4  # after the final drive [Nm]
Y_AXLE_SPEED = 5  # after the final drive [r/min]
Y_UPSHIFT_SPEED = 6  # speed above which the gear goes up now [km/h] (top gear: its maximum speed)
Y_DOWNSHIFT_SPEED = 7  # speed below which the gear goes down now [km/h] (1st, R, N: 0)
NY = 8

# packed parameters
P_RATIO = 0  # Np for gears -1..5 (7 entries)
P_UP = 7  # printed up thresholds U for gears -1..5 [km/h]
P_DOWN = 14  # printed down thresholds D for gears -1..5 [km/h]
P_BAND = 21  # shift hysteresis [km/h]
P_F0 = 22  # zero-throttle upshift fraction [-]
P_FD = 23  # final drive ratio [-]
P_H = 24  # substep [s]
P_DWELL = 25  # minimum time in a gear before a shift in the other direction [s]
P_TAU = 26  # throttle filter time constant [s]
P_INH_THROTTLE = 27  # upshift inhibit: throttle demand at or above which it acts [0..1]
P_INH_ACCEL = 28  # upshift inhibit: acceleration below which the vehicle is not accelerating [m/s^2]
NP = 29


def pack(params: Params) -> FloatArray:
    """The packed parameter vector ``p``; range and consistency checks with one-line errors."""
    o = params.origin
    n = len(GEARS)
    ratios = params.vector("gear_ratios", length=n)
    up = params.vector("upshift_speeds_kph", length=n)
    down = params.vector("downshift_speeds_kph", length=n)
    band = params.number("shift_hysteresis_kph", minimum=0.01)
    f0 = params.number("zero_throttle_upshift_fraction", minimum=0.05, maximum=1.0)
    fd = params.number("final_drive_ratio", minimum=0.01)
    h = params.number("substep_s", minimum=1e-4, maximum=1.0)
    dwell = params.number("shift_dwell_s", minimum=0.0, maximum=10.0)
    tau = params.number("shift_throttle_filter_s", minimum=0.0, maximum=10.0)
    inh_throttle = params.number("upshift_inhibit_throttle_pct", minimum=1.0, maximum=100.0)
    inh_accel = params.number("upshift_inhibit_accel_mps2", minimum=0.0, maximum=2.0)
    if ratios[1] != 0.0:
        raise ConfigError(
            f'{o}: expected parameter "gear_ratios" 0 for neutral (gear 0), but got {ratios[1]}.'
        )
    for k, g in enumerate(GEARS):
        if g != 0 and not ratios[k] > 0.0:
            raise ConfigError(
                f'{o}: expected parameter "gear_ratios" greater than 0 for gear {g}, but got {ratios[k]}.'
            )
    for g in range(1, TOP_GEAR):
        k = g + 1
        if not up[k] > (up[k - 1] if g > 1 else 0.0):
            raise ConfigError(
                f'{o}: expected parameter "upshift_speeds_kph" of gear {g} greater than '
                f"{up[k - 1] if g > 1 else 0.0}, but got {up[k]}."
            )
    for g in range(2, TOP_GEAR + 1):
        k = g + 1
        if not down[k] > 0.0:
            raise ConfigError(
                f'{o}: expected parameter "downshift_speeds_kph" of gear {g} greater than 0, '
                f"but got {down[k]}."
            )
    if not f0 * up[2] > band:  # else 2nd would never shift down to 1st at light throttle, not even at rest
        raise ConfigError(
            f'{o}: expected parameter "shift_hysteresis_kph" less than zero_throttle_upshift_fraction '
            f"x the 1st gear up threshold = {f0 * up[2]:g} km/h, but got {band}."
        )
    p = np.zeros(NP)
    p[P_RATIO : P_RATIO + n] = ratios
    p[P_UP : P_UP + n] = up
    p[P_DOWN : P_DOWN + n] = down
    p[P_BAND] = band
    p[P_F0] = f0
    p[P_FD] = fd
    p[P_H] = h
    p[P_DWELL] = dwell
    p[P_TAU] = tau
    p[P_INH_THROTTLE] = inh_throttle * 0.01
    p[P_INH_ACCEL] = inh_accel
    return p


@njit(cache=True)
def initial_state(p: Any) -> Any:  # pragma: no cover - compiled
    """x0: neutral (the selector sets the gear at reset and at every evaluation), the throttle filter
    not started, no shift made, no load hold."""
    x = np.zeros(NX)
    x[X_THROTTLE] = -1.0
    x[X_SINCE_SHIFT] = NO_SHIFT_S
    return x


@kernel(inline="always")
def signed_ratio(gear: float, p: Any) -> float:  # pragma: no cover - compiled
    """Np of eq 3.7 with the direction: -Np in reverse, 0 in neutral [-]."""
    g = round(gear)
    r = p[P_RATIO + g + 1]
    return float(-r if g < 0 else r)


@kernel(inline="always")
def upshift_speed(g: int, theta: float, p: Any) -> float:  # pragma: no cover - compiled
    """up(g) [km/h] at throttle demand theta (0..1), gears 1..4; the printed maximum speed in top gear."""
    if g >= TOP_GEAR:
        return float(p[P_UP + TOP_GEAR + 1])
    if g < 1:
        return 0.0
    return float(p[P_UP + g + 1] * (p[P_F0] + (1.0 - p[P_F0]) * theta))


@kernel(inline="always")
def downshift_speed(g: int, theta: float, p: Any) -> float:  # pragma: no cover - compiled
    """down(g) [km/h] at throttle demand theta: the printed D capped below up(g-1) - band; 0 for 1st, N, R."""
    if g < 2:
        return 0.0
    return float(min(p[P_DOWN + g + 1], upshift_speed(g - 1, theta, p) - p[P_BAND]))


@kernel(inline="always")
def throttle_fraction(u: Any) -> float:  # pragma: no cover - compiled
    """Throttle demand [%] as 0..1, clamped."""
    return float(min(max(u[U_THROTTLE] * 0.01, 0.0), 1.0))


@kernel(inline="always")
def filtered_throttle(x: Any, u: Any) -> float:  # pragma: no cover - compiled
    """theta [0..1], the filtered demand the shift map reads (the demand itself before the filter has
    started)."""
    th = x[X_THROTTLE]
    return float(th if th >= 0.0 else throttle_fraction(u))


@kernel(inline="always")
def select_gear(
    gear: float, v_kph: float, theta: float, selector: float, p: Any
) -> float:  # pragma: no cover - compiled
    """The gear after one evaluation of the shift map alone (eq 3.8, band; no busyness control) [-]."""
    return shift(gear, v_kph, theta, selector, True, True, p)


@kernel(inline="always")
def shift(
    gear: float, v_kph: float, theta: float, selector: float, up_ok: bool, down_ok: bool, p: Any
) -> float:  # pragma: no cover - compiled
    """The gear after one evaluation of the shift map, upshifts / downshifts only where allowed [-]."""
    if selector <= -0.5:
        return -1.0
    if selector < 0.5:
        return 0.0
    g = round(gear)
    if g < 1:
        g = 1  # into drive: 1st, then up as far as the speed says
    while up_ok and g < TOP_GEAR and v_kph > upshift_speed(g, theta, p):
        g += 1
    while down_ok and g > 1 and v_kph < downshift_speed(g, theta, p):
        g -= 1
    return float(g)


@kernel(inline="always")
def busy_control(x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    """One evaluation of the shift logic with the busyness control (module docstring) on the state."""
    if x[X_THROTTLE] < 0.0:
        x[X_THROTTLE] = throttle_fraction(u)
    theta = x[X_THROTTLE]
    selector = u[U_SELECTOR]
    g0 = round(x[X_GEAR])
    if selector < 0.5 or g0 < 1:  # R, N, or into drive now: the memory starts again
        x[X_LAST_SHIFT] = 0.0
        x[X_SINCE_SHIFT] = NO_SHIFT_S
        x[X_HOLD] = 0.0
    a = u[U_ACCEL]
    loaded = u[U_LOAD_INHIBIT] >= 0.5 and theta >= p[P_INH_THROTTLE]
    dwelling = x[X_SINCE_SHIFT] < p[P_DWELL]
    if x[X_HOLD] > 0.5:
        if not loaded:
            x[X_HOLD] = 0.0
        elif not dwelling:
            if x[X_HOLD] < 1.5:
                x[X_HOLD] = 2.0
                x[X_HOLD_REF] = a
            elif x[X_HOLD_DECEL] + (a - x[X_HOLD_REF]) >= p[P_INH_ACCEL]:
                x[X_HOLD] = 0.0  # the load has gone: the gear above would accelerate now
    up_ok = not (dwelling and x[X_LAST_SHIFT] < 0.0)
    down_ok = not (dwelling and x[X_LAST_SHIFT] > 0.0)
    if loaded and (a < p[P_INH_ACCEL] or x[X_HOLD] > 0.5):
        up_ok = False
    if g0 < 1:  # into drive (at reset too): the gear the speed and the demand say
        up_ok = down_ok = True
    g = round(shift(x[X_GEAR], u[U_VEHICLE_SPEED], theta, selector, up_ok, down_ok, p))
    if g0 >= 1 and g >= 1 and g != g0:
        x[X_LAST_SHIFT] = 1.0 if g > g0 else -1.0
        x[X_SINCE_SHIFT] = 0.0
        if g < g0 and loaded and a < p[P_INH_ACCEL]:  # a load downshift: hold the lower gear
            x[X_HOLD] = 1.0
            x[X_HOLD_DECEL] = a
            x[X_HOLD_REF] = 0.0
    x[X_GEAR] = float(g)


@kernel(inline="always")
def input_speed(w_out: float, gear: float, p: Any) -> float:  # pragma: no cover - compiled
    """Turbine speed for an output shaft speed (inverse of 3.6, any unit); 0 in neutral."""
    return float(w_out * signed_ratio(gear, p))


@kernel
def rhs(t: float, x: Any, u: Any, p: Any, dx: Any) -> None:  # pragma: no cover - compiled
    """No continuous state: the gear changes only in :func:`post_step`."""
    dx[X_GEAR] = 0.0


@kernel
def post_step(t: float, x: Any, u: Any, p: Any) -> None:  # pragma: no cover - compiled
    """The shift logic, once per substep (ideal instantaneous shifts); at reset the gear the speed and
    the demand say at once (no time passes: the filter and the dwell timer advance in :func:`advance`)."""
    busy_control(x, u, p)


@kernel
def outputs(t: float, x: Any, u: Any, p: Any, y: Any) -> None:  # pragma: no cover - compiled
    """Outputs in place (see ``Y_*``)."""
    gear = x[X_GEAR]
    g = round(gear)
    r = signed_ratio(gear, p)
    theta = filtered_throttle(x, u)
    t_out = r * u[U_TURBINE_TORQUE]  # (3.5)
    w_out = u[U_TURBINE_SPEED] / r if r != 0.0 else 0.0  # (3.6)
    y[Y_GEAR] = gear
    y[Y_GEAR_RATIO] = abs(r)
    y[Y_OUTPUT_TORQUE] = t_out
    y[Y_OUTPUT_SPEED] = w_out
    y[Y_AXLE_TORQUE] = t_out * p[P_FD]
    y[Y_AXLE_SPEED] = w_out / p[P_FD]
    y[Y_UPSHIFT_SPEED] = upshift_speed(g, theta, p)
    y[Y_DOWNSHIFT_SPEED] = downshift_speed(g, theta, p)


@kernel
def advance(
    t: float, x: Any, u: Any, p: Any, h: float, n: int, w: Any
) -> float:  # pragma: no cover - compiled
    """n evaluations of the shift logic, one per substep of h [s], each after the throttle filter
    and the dwell timer have advanced by h; returns the end time."""
    theta_in = throttle_fraction(u)
    for _ in range(n):
        t += h
        th = x[X_THROTTLE]
        x[X_THROTTLE] = theta_in if th < 0.0 else th + (theta_in - th) * h / (p[P_TAU] + h)
        x[X_SINCE_SHIFT] = min(x[X_SINCE_SHIFT] + h, NO_SHIFT_S)
        post_step(t, x, u, p)
    return t


INPUT_INDEX = {
    "turbine_torque_nm": U_TURBINE_TORQUE,
    "turbine_speed_rpm": U_TURBINE_SPEED,
    "vehicle_speed_kph": U_VEHICLE_SPEED,
    "throttle_demand_pct": U_THROTTLE,
    "selector": U_SELECTOR,
    "vehicle_accel_mps2": U_ACCEL,
    "load_inhibit": U_LOAD_INHIBIT,
}
OUTPUT_INDEX = {
    "gear": Y_GEAR,
    "gear_ratio": Y_GEAR_RATIO,
    "output_torque_nm": Y_OUTPUT_TORQUE,
    "output_speed_rpm": Y_OUTPUT_SPEED,
    "axle_torque_nm": Y_AXLE_TORQUE,
    "axle_speed_rpm": Y_AXLE_SPEED,
    "upshift_speed_kph": Y_UPSHIFT_SPEED,
    "downshift_speed_kph": Y_DOWNSHIFT_SPEED,
}


class Transmission(CompiledModel):
    """The tractor's 5-speed automatic (seed 004 sec. 3.6, eqs 3.5-3.8), shift logic and final drive."""

    INPUTS: ClassVar[dict[str, Port]] = {
        "turbine_torque_nm": Port("Nm", 0.0, "T_turb, the torque into the transmission"),
        "turbine_speed_rpm": Port("r/min", 0.0, "w_turb, the transmission input speed"),
        "vehicle_speed_kph": Port("km/h", 0.0, "vehicle speed for the shift logic"),
        "throttle_demand_pct": Port("%", 100.0, "throttle demand for the shift logic (0..100)"),
        "selector": Port("-", 1.0, "-1 reverse, 0 neutral, 1 drive (automatic 1st-5th)"),
        "vehicle_accel_mps2": Port("m/s^2", 0.0, "vehicle acceleration for the upshift inhibit under load"),
        "load_inhibit": Port("0/1", 0.0, "1 enables the upshift inhibit under load (0: the map alone)"),
    }
    OUTPUTS: ClassVar[dict[str, Port]] = {
        "gear": Port("-", 0.0, "engaged gear, -1..5"),
        "gear_ratio": Port("-", 0.0, "Np of eq 3.7 (reverse: 5, turning the other way)"),
        "output_torque_nm": Port("Nm", 0.0, "T_out = Np T_turb (eq 3.5), negative in reverse"),
        "output_speed_rpm": Port("r/min", 0.0, "w_out = w_turb / Np (eq 3.6); 0 in neutral"),
        "axle_torque_nm": Port("Nm", 0.0, "torque after the final drive"),
        "axle_speed_rpm": Port("r/min", 0.0, "speed after the final drive"),
        "upshift_speed_kph": Port("km/h", 0.0, "speed above which the gear goes up (top gear: its maximum)"),
        "downshift_speed_kph": Port("km/h", 0.0, "speed below which the gear goes down (0 in 1st, N, R)"),
    }
    PARAMS_FILE: ClassVar[Path | None] = Path(__file__).with_name("transmission.yaml")

    KERNELS = Kernels(advance, outputs, post_step, initial_state)
    POST_STEP_ON_RESET = True
    INPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(INPUT_INDEX)
    OUTPUT_ORDER: ClassVar[tuple[str, ...]] = index_order(OUTPUT_INDEX)
    STATE_NAMES: ClassVar[tuple[str, ...]] = (
        "gear",
        "filtered_throttle",
        "time_since_shift_s",
        "last_shift_direction",
        "load_hold",
        "load_hold_decel_mps2",
        "load_hold_ref_mps2",
    )

    def compile_params(self, params: Params) -> tuple[FloatArray, float]:
        p = pack(params)
        return p, float(p[P_H])
