"""Controller building blocks shared by the controllers: PI, slew limiter, low-pass, alpha-beta tracker,
1-D table.

Every block passes the caller's units through: with a signal in unit ``U`` and time in s, a PI's
error is in ``U``, its gains in ``V/U`` and ``V/(U s)`` for an output in ``V``; a slew rate is in
``U/s``; a low-pass filter's time constant in s; a tracker's rate in ``U/s``; a table maps the unit
of its breakpoints to that of its values.
Each block is a small class with ``reset()`` and one method that returns its output.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from typing import Literal

from rig.errors import ConfigError


def clamp(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]`` (returned unchanged when inside, and when NaN)."""
    return lo if x < lo else hi if x > hi else x


def slew(prev: float, target: float, rate: float, dt: float) -> float:
    """``target`` approached from ``prev`` by at most ``rate * dt`` (units U, U/s, s)."""
    step = rate * dt
    return prev + clamp(target - prev, -step, step)


def interp(x: float, xs: Sequence[float], ys: Sequence[float]) -> float:
    """Piecewise-linear look-up of ``x`` in ``xs`` (non-decreasing, not checked), held at the ends.

    Use ``Table1D`` for a table from a parameter file (it checks the breakpoints once); this form is
    for a table that changes every call, such as one row of a 2-D map.
    """
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect.bisect_right(xs, x)  # xs[i - 1] <= x < xs[i]: never a zero-width segment
    x0, x1, y0, y1 = xs[i - 1], xs[i], ys[i - 1], ys[i]
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0)


class PI:
    """PI controller with feed-forward, output limits and clamping anti-windup.

    ``u = ff + kp e + i``, output ``clamp(u, lo, hi)``; units: error ``e`` in U, output, ``ff``,
    ``lo``, ``hi`` and the integral ``i`` in Y, ``kp`` in Y/U, ``ki`` in Y/(U s), ``dt`` in s.

    - clamping anti-windup: ``i += ki e dt`` only while ``u`` is not at or past a limit in the
      direction of ``e``, so the output leaves the limit as soon as the error changes sign;
    - integrator separation: it integrates only while ``|e| <= band`` and the caller's
      ``integrate`` is true (e.g. a plant state in which the error is meaningful);
    - ``form``: ``"backward"`` (backward Euler) puts this step's increment into this step's output,
      ``"forward"`` (forward Euler) outputs ``u`` with the integral of the previous steps.
    """

    __slots__ = ("band", "form", "hi", "integral", "ki", "kp", "lo")

    def __init__(self, kp: float, ki: float, lo: float, hi: float, *, band: float = math.inf,
                 form: Literal["backward", "forward"] = "backward") -> None:
        self.kp = kp
        self.ki = ki
        self.lo = lo
        self.hi = hi
        self.band = band
        self.form = form
        self.integral = 0.0

    def reset(self) -> None:
        self.integral = 0.0

    def step(self, error: float, ff: float, dt: float, integrate: bool = True) -> float:
        """Output for ``error`` and feed-forward ``ff`` over ``dt``; integrates as the docstring says."""
        u = ff + self.kp * error + self.integral
        if (integrate and abs(error) <= self.band
                and (u < self.hi or error < 0.0) and (u > self.lo or error > 0.0)):
            self.integral += self.ki * error * dt
            if self.form == "backward":
                u = ff + self.kp * error + self.integral
        return clamp(u, self.lo, self.hi)

    def hold(self, ff: float) -> float:
        """Output with the error unknown (feedback lost): ``clamp(ff + i)``, the integral frozen."""
        return clamp(ff + self.integral, self.lo, self.hi)


class SlewLimiter:
    """Rate limiter: ``value`` follows the target by at most ``rate * dt`` per step.

    Units: target and value in U, ``rate`` in U/s, ``dt`` in s. ``step`` may clamp the new value
    into ``[lo, hi]`` (a signal's range or a limit that changes from step to step), which the next
    step then starts from.
    """

    __slots__ = ("initial", "rate", "value")

    def __init__(self, rate: float, initial: float = 0.0) -> None:
        self.rate = rate
        self.initial = initial
        self.value = initial

    def reset(self, value: float | None = None) -> None:
        """Back to ``value`` (default: the initial value)."""
        self.value = self.initial if value is None else value

    def step(self, target: float, dt: float, lo: float = -math.inf, hi: float = math.inf) -> float:
        self.value = clamp(slew(self.value, target, self.rate, dt), lo, hi)
        return self.value


class LowPass:
    """First-order low-pass filter ``tau dy/dt = x - y``, discretised exactly for a held input.

    Units: input ``x`` and output ``y`` in U, ``tau`` and ``dt`` in s. Each step moves ``y`` by
    ``(1 - exp(-dt / tau)) (x - y)``, so the filter is the same at any step size; ``tau = 0`` passes
    the input through. The first sample after construction or :meth:`reset` without a value sets
    the output (no start-up transient from 0), as a sensor filter that starts on its first reading.
    """

    __slots__ = ("started", "tau", "y")

    def __init__(self, tau: float) -> None:
        if not tau >= 0.0:  # also rejects NaN
            raise ConfigError(f"low-pass time constant must be greater than or equal to 0 s, but got {tau}.")
        self.tau = tau
        self.y = 0.0
        self.started = False

    def reset(self, value: float | None = None) -> None:
        """Forget the past; with ``value`` the output starts there, else at the next sample."""
        self.y = 0.0 if value is None else value
        self.started = value is not None

    def step(self, x: float, dt: float) -> float:
        """Output after ``dt`` [s] with input ``x`` held over it."""
        if not self.started or self.tau <= 0.0:
            self.y, self.started = x, True
            return self.y
        self.y += (1.0 - math.exp(-dt / self.tau)) * (x - self.y)
        return self.y


class AlphaBetaTracker:
    """Alpha-beta tracker of a sampled signal: value and rate, updated on each new sample.

    Units: sample ``z`` and value ``x`` in U, ``rate`` in U/s, times ``t`` in s (any origin).
    ``update(z, t)`` predicts with the rate over the time since the last sample and corrects with
    the residual (gain ``alpha`` on the value, ``beta / dt`` on the rate); the first sample sets the
    value with rate 0, a sample not later than the last is ignored. ``value(t)`` extrapolates to
    ``t``, so a controller step between two samples sees a current estimate.
    """

    __slots__ = ("alpha", "beta", "rate", "started", "t", "x")

    def __init__(self, alpha: float, beta: float) -> None:
        self.alpha = alpha
        self.beta = beta
        self.reset()

    def reset(self) -> None:
        self.x = 0.0
        self.rate = 0.0
        self.t = 0.0
        self.started = False

    def update(self, z: float, t: float) -> float:
        """Take sample ``z`` at ``t``; returns the corrected value."""
        if not self.started:
            self.x, self.rate, self.t, self.started = z, 0.0, t, True
            return self.x
        dt = t - self.t
        if dt <= 0.0:
            return self.x
        pred = self.x + self.rate * dt
        r = z - pred
        self.x = pred + self.alpha * r
        self.rate += self.beta / dt * r
        self.t = t
        return self.x

    def value(self, t: float) -> float:
        return self.x + self.rate * (t - self.t) if self.started else self.x


class Table1D:
    """Piecewise-linear table y(x), held at the end values outside the breakpoints.

    Units: ``x`` and the breakpoints ``xs`` in X, the values ``ys`` and the result in Y. The
    breakpoints must strictly increase; ``name`` (and ``origin``, the file) name the table in the
    error otherwise.
    """

    __slots__ = ("name", "xs", "ys")

    def __init__(self, name: str, xs: Sequence[float], ys: Sequence[float], origin: str = "<inline>") -> None:
        where = f'{origin}: table "{name}"'
        if not xs:
            raise ConfigError(f"{where} must have at least 1 breakpoint, but got 0.")
        if len(ys) != len(xs):
            raise ConfigError(f"{where} must have {len(xs)} values (one per breakpoint), but got {len(ys)}.")
        for i in range(1, len(xs)):
            if not xs[i] > xs[i - 1]:  # also rejects NaN
                raise ConfigError(
                    f"{where} breakpoints must increase, but got {xs[i]} after {xs[i - 1]} (index {i})."
                )
        self.name = name
        self.xs = list(xs)
        self.ys = list(ys)

    def reset(self) -> None:
        """Nothing to reset: a table has no state (the method keeps the blocks' common interface)."""

    def lookup(self, x: float) -> float:
        return interp(x, self.xs, self.ys)
