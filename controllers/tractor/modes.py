"""The tractor VCU's event-driven mode logic (seed 004 sec. 3.1.1, fig. 3.3) as an explicit state machine.

Modes are the values of ``VCU_TractorStatus.VCU_OperatingMode`` in dbc/tractor_hev.dbc. The thesis
names the inputs ("vehicle speed sensor, brake pedal input sensor, battery state of charge sensor,
and engine speed sensor") and four modes; the rules below are its words where it has them and the
VCU's calibration (``vcu.yaml``, marked "chosen") where it is silent:

- **Start**: "the motor ... generates required torque to the wheel by using power from the battery,
  when the SOC% is greater than 30 %. If the SOC% is less than 30 %, the motor gives an initial
  push to start the ICE and ICE runs the vehicle" (what drives is the VCU's business, not the mode
  logic's). Left for the drive mode once the vehicle moves at ``start_exit_speed_kmh`` (chosen).
- **Drive**, as **Accelerate** (engine and motor) or **Cruise** (engine, the generator charging): the
  thesis compares the mean of a buffer of past speeds (``oldspeed``) with the current speed "to know
  the vehicle condition, whether it is in the accelerating mode or cruise mode". Here (chosen
  thresholds): Cruise -> Accelerate when the speed error ``|v_d| - |v|`` exceeds
  ``accelerate_error_kmh`` or the vehicle loses speed (``|v| - mean < -trend_kmh``, a hill: "high power
  requirement at the wheels"); Accelerate -> Cruise when the error is below ``cruise_error_kmh`` and
  ``||v| - mean| <= trend_kmh`` (constant speed: "constant power is needed at the wheels") and the
  speed PI's output ``a`` below ``cruise_max_accel_demand`` for ``accelerate_min_s`` (no motor on /
  off chatter at a hill); Cruise -> Accelerate also when ``a``
  has stayed at ``high_power_accel_demand`` or more for ``high_power_s`` (a hill or a drawbar load at
  full power: "high power requirement at the wheels"; the VCU's power lock-up comes first).
- **Brake**: from the brake pedal (``brake_on_pct``), left below ``brake_off_pct`` (hysteresis,
  chosen); the park switch while moving faster than ``park_max_speed_kmh`` brakes too (chosen: the
  tractor is stopped before it parks).
- **ParkCharge**: the park switch at (near) standstill; left to Start when the switch opens.
- **SafeState** (a rig convention): entered by the VCU's supervision (:meth:`ModeLogic.enter_safe`),
  latched until the driver's park switch with the feedback healthy and the vehicle at standstill,
  which leads to ParkCharge (chosen).

Priority each mode-logic step: SafeState > park > brake > start / drive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# VCU_TractorStatus.VCU_OperatingMode
START, ACCELERATE, CRUISE, BRAKE, PARK_CHARGE, SAFE_STATE = range(6)
MODE_NAMES = ("Start", "Accelerate", "Cruise", "Brake", "ParkCharge", "SafeState")
# VCU_TractorStatus.VCU_SafeStateReason
REASON_NONE, REASON_FEEDBACK_TIMEOUT, REASON_E2E_ERROR, REASON_IMPLAUSIBLE_SPEED = range(4)
REASON_NAMES = ("None", "FeedbackTimeout", "E2E_Error", "ImplausibleSpeed")


@dataclass(frozen=True, slots=True)
class ModeSettings:
    """Thresholds of the mode logic (``vcu.yaml``). Units: km/h, %."""

    start_soc_pct: float  # Start: the motor drives above it, else it starts the engine (thesis: 30 %)
    start_exit_speed_kmh: float  # Start -> drive at this speed
    accelerate_error_kmh: float  # Cruise -> Accelerate above this speed error
    cruise_error_kmh: float  # Accelerate -> Cruise below this speed error ...
    trend_kmh: float  # ... with the speed within this of the buffer mean
    brake_on_pct: float  # brake pedal: Brake from this travel ...
    brake_off_pct: float  # ... left below this one
    park_max_speed_kmh: float  # ParkCharge only below this speed
    high_power_accel_demand: float  # a at or above it: "high power requirement at the wheels" ...
    high_power_s: float  # ... for this long [s]: Cruise -> Accelerate
    cruise_max_accel_demand: float  # Accelerate -> Cruise only below this a (hysteresis) ...
    accelerate_min_s: float  # ... held for this long [s]


@dataclass(frozen=True, slots=True)
class ModeInputs:
    """What the mode logic reads at one of its steps. Units: km/h, %."""

    speed_kmh: float  # filtered ground speed, signed (negative in reverse)
    speed_demand_kmh: float  # driver's speed demand, signed
    buffer_mean_kmh: float  # mean of the speed buffer (oldspeed)
    brake_pedal_pct: float
    park: bool
    soc_pct: float
    feedback_ok: bool  # no timeout, no E2E error, no implausible speed now (SafeState exit)
    accel_demand: float = 0.0  # the speed PI's demand as a fraction of the engine's torque (>= 0)


@dataclass(frozen=True, slots=True)
class Transition:
    """A mode change at ``t_s`` [s], with why (one line) and the values it was decided on."""

    t_s: float
    old: int
    new: int
    why: str
    fields: dict[str, float | str]

    @property
    def text(self) -> str:
        return f"{MODE_NAMES[self.old]} -> {MODE_NAMES[self.new]} ({self.why})"


class ModeLogic:
    """The state machine; :meth:`update` once per mode-logic step (TS = 0.1 s), see the module docstring."""

    def __init__(self, settings: ModeSettings) -> None:
        self.s = settings
        self.mode = START
        self.reason = REASON_NONE
        self.since_s = 0.0
        self.high_since_s = math.inf  # since when a >= high_power_accel_demand
        self.low_since_s = math.inf  # since when a < cruise_max_accel_demand

    def reset(self) -> None:
        self.mode = START
        self.reason = REASON_NONE
        self.since_s = 0.0
        self.high_since_s = math.inf
        self.low_since_s = math.inf

    def _go(self, t: float, new: int, why: str, x: ModeInputs | None, **extra: float | str) -> Transition:
        fields: dict[str, float | str] = {"from": MODE_NAMES[self.mode], "to": MODE_NAMES[new]}
        if x is not None:
            fields.update(
                speed_kmh=round(x.speed_kmh, 3),
                speed_demand_kmh=round(x.speed_demand_kmh, 3),
                buffer_mean_kmh=round(x.buffer_mean_kmh, 3),
                brake_pedal_pct=round(x.brake_pedal_pct, 2),
                park=float(x.park),
                soc_pct=round(x.soc_pct, 2),
            )
        fields.update(extra)
        tr = Transition(t, self.mode, new, why, fields)
        self.mode = new
        self.since_s = t
        return tr

    def enter_safe(self, t: float, reason: int, why: str, **extra: float | str) -> Transition | None:
        """SafeState for ``reason`` (from any mode; None when already there: the first reason is kept)."""
        if self.mode == SAFE_STATE:
            return None
        self.reason = reason
        return self._go(
            t, SAFE_STATE, f"{REASON_NAMES[reason]}: {why}", None, reason=REASON_NAMES[reason], **extra
        )

    def update(self, t: float, x: ModeInputs) -> Transition | None:
        """One mode-logic step: the transition taken, or None."""
        s = self.s
        v = abs(x.speed_kmh)
        if x.accel_demand < s.high_power_accel_demand:
            self.high_since_s = math.inf
        elif math.isinf(self.high_since_s):
            self.high_since_s = t
        if x.accel_demand >= s.cruise_max_accel_demand:
            self.low_since_s = math.inf
        elif math.isinf(self.low_since_s):
            self.low_since_s = t
        if self.mode == SAFE_STATE:
            if x.park and x.feedback_ok and v <= s.park_max_speed_kmh:
                self.reason = REASON_NONE
                return self._go(
                    t, PARK_CHARGE, f"park switch at {v:.2f} km/h, feedback healthy: safe state released", x
                )
            return None
        if x.park:
            if v <= s.park_max_speed_kmh:
                if self.mode != PARK_CHARGE:
                    return self._go(
                        t, PARK_CHARGE, f"park switch at {v:.2f} km/h <= {s.park_max_speed_kmh:g} km/h", x
                    )
                return None
            if self.mode != BRAKE:
                return self._go(
                    t,
                    BRAKE,
                    f"park switch at {v:.2f} km/h > {s.park_max_speed_kmh:g} km/h: stopping first",
                    x,
                )
            return None
        if self.mode == BRAKE:
            if x.brake_pedal_pct > s.brake_off_pct:
                return None
            if v < s.start_exit_speed_kmh:
                return self._go(
                    t,
                    START,
                    f"brake pedal {x.brake_pedal_pct:.1f} % <= {s.brake_off_pct:g} %, "
                    f"speed {v:.2f} km/h < {s.start_exit_speed_kmh:g} km/h",
                    x,
                )
            return self._drive(t, x, ACCELERATE, released=True)
        if x.brake_pedal_pct >= s.brake_on_pct:
            return self._go(t, BRAKE, f"brake pedal {x.brake_pedal_pct:.1f} % >= {s.brake_on_pct:g} %", x)
        if self.mode == PARK_CHARGE:
            return self._go(t, START, "park switch released", x)
        if self.mode == START:
            if v >= s.start_exit_speed_kmh:
                return self._drive(t, x, ACCELERATE, released=True)
            return None
        return self._drive(t, x, self.mode, released=False)

    def _drive(self, t: float, x: ModeInputs, current: int, *, released: bool) -> Transition | None:
        """Accelerate or Cruise from the speed error and the speed buffer's mean (oldspeed)."""
        s = self.s
        v = abs(x.speed_kmh)
        err = abs(x.speed_demand_kmh) - v
        trend = v - abs(x.buffer_mean_kmh)
        if current == CRUISE:
            if err > s.accelerate_error_kmh:
                why = f"speed error {err:.2f} km/h > {s.accelerate_error_kmh:g} km/h"
                return self._go(
                    t, ACCELERATE, why, x, speed_error_kmh=round(err, 3), trend_kmh=round(trend, 3)
                )
            if trend < -s.trend_kmh:
                why = f"losing speed: {v:.2f} km/h vs buffer mean {abs(x.buffer_mean_kmh):.2f} km/h"
                return self._go(
                    t, ACCELERATE, why, x, speed_error_kmh=round(err, 3), trend_kmh=round(trend, 3)
                )
            if t - self.high_since_s >= s.high_power_s - 1e-9:
                why = (
                    f"high power: accel demand {x.accel_demand:.2f} for {t - self.high_since_s:.1f} s, "
                    f"speed error {err:.2f} km/h"
                )
                return self._go(
                    t, ACCELERATE, why, x, speed_error_kmh=round(err, 3), trend_kmh=round(trend, 3)
                )
            return None
        cruise = (
            err < s.cruise_error_kmh
            and abs(trend) <= s.trend_kmh
            and x.accel_demand < s.cruise_max_accel_demand
            and (current != ACCELERATE or t - self.low_since_s >= s.accelerate_min_s - 1e-9)
        )
        new = CRUISE if cruise else ACCELERATE
        if new == current and not released:
            return None
        if cruise:
            why = (
                f"speed error {err:.2f} km/h < {s.cruise_error_kmh:g} km/h, speed {v:.2f} km/h within "
                f"{s.trend_kmh:g} km/h of buffer mean {abs(x.buffer_mean_kmh):.2f} km/h"
            )
        elif released:
            why = f"speed {v:.2f} km/h, error {err:.2f} km/h: power needed (not cruising)"
        else:
            why = (
                f"speed error {err:.2f} km/h, speed {v:.2f} km/h vs buffer mean "
                f"{abs(x.buffer_mean_kmh):.2f} km/h"
            )
        return self._go(t, new, why, x, speed_error_kmh=round(err, 3), trend_kmh=round(trend, 3))
