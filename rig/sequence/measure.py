"""Online measurements with limits, OpenHTF-style: taken at the loop period, judged against limits.

A measurement is an object fed once per loop cycle, in the loop thread, over a window the caller
opens (creates it) and closes (reads :meth:`Measurement.result`)::

    m = RiseTime(initial=0.0, final=20.0)        # a 0 -> 20 % stroke step
    ...each cycle: m.update(view.t_ns, position())
    record = spec.judge(m.result(), t_start_ns=t0, t_end_ns=view.t_ns, message=m.note())

``update()`` is O(1) in time and memory: running sums and a few remembered samples, never a list
that grows with the window. Times are integer ns (``t_ns``, the loop's schedule time); results of
time kinds are in s, of :class:`Overshoot` in % of the step, of the others in the unit of the
signal fed (the unit the caller names in :class:`MeasurementSpec`).

A NaN sample makes the result NaN (and so the verdict FAIL): a measurement never hides a value that
was missing. A result that could not be measured (a threshold never crossed, no sample) is NaN too,
and :meth:`Measurement.note` says why in one line.

Crossing times of :class:`RiseTime` and :class:`SettlingTime` are interpolated linearly between the
two samples around the crossing, so they are not quantised to the loop period; :class:`TimeBetween`
and :class:`CycleStats` are event times and are the cycle times at which the event was seen.
"""

from __future__ import annotations

import abc
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import ClassVar, cast

from rig.sequence.errors import SequenceError, SourcePos
from rig.sequence.records import NO_STEP, MeasurementRecord
from rig.sequence.verdict import Verdict

NAN = math.nan


def _fmt(value: float) -> str:
    """A limit or parameter as a user wrote it: ``5``, ``1.26``, ``0.189`` (10 significant digits)."""
    return format(value, ".10g")


def _error(pos: SourcePos | None, what: str, text: str) -> SequenceError:
    """``FILE:LINE:COL: what: text`` when the position is known, else ``what: text``."""
    if pos is None:
        return SequenceError(what, text)
    return SequenceError(pos, f"{what}: {text}")


def _number(value: object, name: str, what: str, pos: SourcePos | None) -> float:
    """``value`` as a finite float, or a :class:`SequenceError` naming parameter ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _error(pos, what, f'Expected "{name}" a finite number, but got {value!r}.')
    return float(value)


def _holds(value: float) -> bool:
    """A condition value (1.0/0.0 from an evaluator) holds: non-zero and not NaN."""
    return value != 0.0 and value == value


# --------------------------------------------------------------------------------------- limits


@dataclass(frozen=True)
class Limits:
    """Limits of a measured value [the measurement's unit]: ``low <= x <= high`` (either side may
    be absent), or ``x == equals ± tolerance``; with none, the value is only recorded (always PASS
    unless NaN). Bounds are inclusive. ``pos`` (keyword only) places errors in a sequence file.
    """

    low: float | None = None
    high: float | None = None
    equals: float | None = None
    tolerance: float = 0.0
    pos: SourcePos | None = field(default=None, compare=False, kw_only=True)

    def __post_init__(self) -> None:
        for name in ("low", "high", "equals"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _number(value, name, "limits", self.pos))
        tolerance = _number(self.tolerance, "tolerance", "limits", self.pos)
        object.__setattr__(self, "tolerance", tolerance)
        if tolerance < 0.0:
            raise _error(self.pos, "limits", f'Expected "tolerance" greater than or equal to 0, but got {_fmt(tolerance)}.')
        if self.equals is not None and (self.low is not None or self.high is not None):
            raise _error(self.pos, "limits", f'Expected either "equals" or "low"/"high", but got both (equals {_fmt(self.equals)}).')
        if self.equals is None and tolerance != 0.0:
            raise _error(self.pos, "limits", f'Expected "tolerance" only with "equals", but got tolerance {_fmt(tolerance)} without it.')
        if self.low is not None and self.high is not None and self.low > self.high:
            raise _error(self.pos, "limits", f'Expected "low" less than or equal to "high" ({_fmt(self.high)}), but got {_fmt(self.low)}.')

    @property
    def bounded(self) -> bool:
        """True when there is any limit (False: the value is only recorded)."""
        return self.low is not None or self.high is not None or self.equals is not None

    def check(self, value: float) -> Verdict:
        """PASS when ``value`` is within the limits (or there are none); FAIL outside or NaN."""
        if value != value:
            return Verdict.FAIL
        if self.equals is not None:
            low: float | None = self.equals - self.tolerance
            high: float | None = self.equals + self.tolerance
        else:
            low, high = self.low, self.high
        if low is not None and value < low:
            return Verdict.FAIL
        if high is not None and value > high:
            return Verdict.FAIL
        return Verdict.PASS

    def describe(self) -> str:
        """The limits as text: ``"0 <= x <= 5"``, ``"x >= 0"``, ``"== 1.26 ± 0.189"``; "" if none."""
        if self.equals is not None:
            if self.tolerance:
                return f"== {_fmt(self.equals)} ± {_fmt(self.tolerance)}"
            return f"== {_fmt(self.equals)}"
        if self.low is not None and self.high is not None:
            return f"{_fmt(self.low)} <= x <= {_fmt(self.high)}"
        if self.low is not None:
            return f"x >= {_fmt(self.low)}"
        if self.high is not None:
            return f"x <= {_fmt(self.high)}"
        return ""


# ---------------------------------------------------------------------------------- measurements


class Measurement(abc.ABC):
    """One online measurement over a window: ``update(t_ns, *inputs)`` each cycle, then ``result()``.

    Class attributes: ``kind`` (its name in sequences and :data:`KINDS`), ``inputs`` (the names of
    the values ``update`` takes after ``t_ns``, in order), ``result_unit`` (the unit of the result,
    ``None``: the unit of the signal fed).
    """

    kind: ClassVar[str]
    inputs: ClassVar[tuple[str, ...]]
    result_unit: ClassVar[str | None]
    update: Callable[..., None]
    """``update(t_ns: int, *values: float)`` once per cycle; ``len(values) == len(inputs)``."""

    @abc.abstractmethod
    def result(self) -> float:
        """The measured value [``result_unit``, else the signal's unit]; NaN if not measurable."""

    def note(self) -> str:
        """Why :meth:`result` is NaN, in one line ("" when it is a number)."""
        return ""


class _Samples(Measurement):
    """Common state: the number of samples and of NaN samples seen."""

    def __init__(self) -> None:
        self._n = 0
        self._nan = 0

    def _missing(self) -> str:
        """The note for a result that is NaN because of the samples ("" when there is a result)."""
        if self._nan:
            return f"{self._nan} of {self._n} samples were NaN"
        if not self._n:
            return "no sample in the window"
        return ""

    def note(self) -> str:
        return self._missing()


class ValueAt(_Samples):
    """The value at the instant the measurement is taken: the last sample fed [signal unit]."""

    kind = "value_at"
    inputs = ("value",)
    result_unit = None

    def __init__(self, *, pos: SourcePos | None = None) -> None:
        super().__init__()
        self._value = NAN

    def update(self, t_ns: int, value: float) -> None:
        """Remember ``value`` [signal unit] at schedule time ``t_ns`` [ns]."""
        self._n += 1
        self._value = value

    def result(self) -> float:
        return self._value

    def note(self) -> str:
        if not self._n:
            return "no sample in the window"
        return "the value was NaN" if self._value != self._value else ""


class _Extremes(_Samples):
    """Running minimum and maximum of the samples [signal unit]."""

    inputs = ("value",)
    result_unit = None

    def __init__(self, *, pos: SourcePos | None = None) -> None:
        super().__init__()
        self._min = math.inf
        self._max = -math.inf

    def update(self, t_ns: int, value: float) -> None:
        """Take ``value`` [signal unit] at schedule time ``t_ns`` [ns]."""
        self._n += 1
        if value != value:
            self._nan += 1
            return
        if value < self._min:
            self._min = value
        if value > self._max:
            self._max = value

    def _valid(self) -> bool:
        return self._n > 0 and not self._nan


class Minimum(_Extremes):
    """The smallest sample over the window [signal unit]."""

    kind = "min"

    def result(self) -> float:
        return self._min if self._valid() else NAN


class Maximum(_Extremes):
    """The largest sample over the window [signal unit]."""

    kind = "max"

    def result(self) -> float:
        return self._max if self._valid() else NAN


class PeakToPeak(_Extremes):
    """Largest minus smallest sample over the window [signal unit]."""

    kind = "peak_to_peak"

    def result(self) -> float:
        return self._max - self._min if self._valid() else NAN


class _Sums(_Samples):
    """Running sum and sum of squares of one input (or of the difference of two) [signal unit]."""

    result_unit = None

    def __init__(self, *, pos: SourcePos | None = None) -> None:
        super().__init__()
        self._sum = 0.0
        self._sum_sq = 0.0
        self._max_abs = 0.0

    def _take(self, value: float) -> None:
        self._n += 1
        if value != value:
            self._nan += 1
            return
        self._sum += value
        self._sum_sq += value * value
        magnitude = abs(value)
        if magnitude > self._max_abs:
            self._max_abs = magnitude

    def _valid(self) -> bool:
        return self._n > 0 and not self._nan


class Mean(_Sums):
    """The mean of the samples over the window (one sample per loop cycle) [signal unit]."""

    kind = "mean"
    inputs = ("value",)

    def update(self, t_ns: int, value: float) -> None:
        """Take ``value`` [signal unit] at schedule time ``t_ns`` [ns]."""
        self._take(value)

    def result(self) -> float:
        return self._sum / self._n if self._valid() else NAN


class Rms(_Sums):
    """The root mean square of the samples over the window [signal unit]."""

    kind = "rms"
    inputs = ("value",)

    def update(self, t_ns: int, value: float) -> None:
        """Take ``value`` [signal unit] at schedule time ``t_ns`` [ns]."""
        self._take(value)

    def result(self) -> float:
        return math.sqrt(self._sum_sq / self._n) if self._valid() else NAN


class RmsError(_Sums):
    """The RMS of ``actual - reference`` over the window [signal unit]."""

    kind = "rms_error"
    inputs = ("actual", "reference")

    def update(self, t_ns: int, actual: float, reference: float) -> None:
        """Take ``actual`` and ``reference`` [signal unit] at schedule time ``t_ns`` [ns]."""
        self._take(actual - reference)

    def result(self) -> float:
        return math.sqrt(self._sum_sq / self._n) if self._valid() else NAN


class MaxError(_Sums):
    """The largest ``|actual - reference|`` over the window [signal unit]."""

    kind = "max_error"
    inputs = ("actual", "reference")

    def update(self, t_ns: int, actual: float, reference: float) -> None:
        """Take ``actual`` and ``reference`` [signal unit] at schedule time ``t_ns`` [ns]."""
        self._take(actual - reference)

    def result(self) -> float:
        return self._max_abs if self._valid() else NAN


class Count(_Sums):
    """The number of events over the window: the sum of the increments fed [events, or the unit
    named]; the caller feeds 1 per event, or the cycle's change of a counter (E2E errors, frames).
    """

    kind = "count"
    inputs = ("increment",)

    def update(self, t_ns: int, increment: float) -> None:
        """Add ``increment`` [events] seen at schedule time ``t_ns`` [ns]."""
        self._take(increment)

    def result(self) -> float:
        return self._sum if not self._nan else NAN

    def note(self) -> str:
        return f"{self._nan} of {self._n} increments were NaN" if self._nan else ""


class TimeBetween(Measurement):
    """Time from the first cycle where condition ``a`` holds to the first cycle, the same or later,
    where ``b`` holds [s]. Conditions hold when non-zero and not NaN (evaluators give 1.0/0.0).
    """

    kind = "time_between"
    inputs = ("a", "b")
    result_unit = "s"

    def __init__(self, *, pos: SourcePos | None = None) -> None:
        self._t_a_ns: int | None = None
        self._t_b_ns: int | None = None

    def update(self, t_ns: int, a: float, b: float) -> None:
        """Look at conditions ``a`` and ``b`` (1.0/0.0) at schedule time ``t_ns`` [ns]."""
        if self._t_a_ns is None:
            if not _holds(a):
                return
            self._t_a_ns = t_ns
        if self._t_b_ns is None and _holds(b):
            self._t_b_ns = t_ns

    def result(self) -> float:
        if self._t_a_ns is None or self._t_b_ns is None:
            return NAN
        return (self._t_b_ns - self._t_a_ns) / 1e9

    def note(self) -> str:
        if self._t_a_ns is None:
            return "the start condition never held"
        if self._t_b_ns is None:
            return "the end condition never held after the start condition"
        return ""


def _crossing_ns(t0_ns: int, y0: float, t1_ns: int, y1: float, level: float) -> float:
    """The time [ns] where the line through (t0, y0), (t1, y1) reaches ``level`` (y0 != y1)."""
    return t0_ns + (t1_ns - t0_ns) * (level - y0) / (y1 - y0)


def _step(initial: object, final: object, what: str, pos: SourcePos | None) -> tuple[float, float]:
    """``initial`` and ``final`` as floats; they must differ (a step of zero size has no shape)."""
    x0 = _number(initial, "initial", what, pos)
    x1 = _number(final, "final", what, pos)
    if x0 == x1:
        raise _error(pos, what, f'Expected "final" different from "initial" ({_fmt(x0)}), but got {_fmt(x1)}.')
    return x0, x1


class RiseTime(_Samples):
    """Time for a step response from ``initial`` to ``final`` [signal unit] to go from ``low_frac``
    to ``high_frac`` of the step (default 10 % to 90 %) [s], first crossings, interpolated between
    samples. Rising and falling steps both work. The window must start before the response passes
    ``low_frac`` (else NaN: the start of the rise was not seen).
    """

    kind = "rise_time"
    inputs = ("value",)
    result_unit = "s"

    def __init__(
        self,
        *,
        initial: float,
        final: float,
        low_frac: float = 0.1,
        high_frac: float = 0.9,
        pos: SourcePos | None = None,
    ) -> None:
        super().__init__()
        self._initial, final_ = _step(initial, final, self.kind, pos)
        self._span = final_ - self._initial
        self._low = _number(low_frac, "low_frac", self.kind, pos)
        self._high = _number(high_frac, "high_frac", self.kind, pos)
        if not 0.0 <= self._low < self._high <= 1.0:
            raise _error(
                pos, self.kind,
                f'Expected 0 <= "low_frac" < "high_frac" <= 1, but got low_frac {_fmt(self._low)} and high_frac {_fmt(self._high)}.',
            )
        self._t_prev_ns = 0
        self._y_prev = NAN
        self._t_low_ns: float | None = None  # interpolated first crossing of low_frac [ns]
        self._t_high_ns: float | None = None  # interpolated first crossing of high_frac [ns]
        self._started_above = False

    def update(self, t_ns: int, value: float) -> None:
        """Take ``value`` [signal unit] at schedule time ``t_ns`` [ns]."""
        self._n += 1
        if value != value:
            self._nan += 1
            return
        y = (value - self._initial) / self._span  # fraction of the step done
        if self._t_low_ns is None and not self._started_above and y >= self._low:
            if self._n - self._nan == 1:
                self._started_above = True
            else:  # the previous sample was below low_frac
                self._t_low_ns = _crossing_ns(self._t_prev_ns, self._y_prev, t_ns, y, self._low)
        if self._t_low_ns is not None and self._t_high_ns is None and y >= self._high:
            # the previous sample was below high_frac, else the crossing was taken then
            self._t_high_ns = _crossing_ns(self._t_prev_ns, self._y_prev, t_ns, y, self._high)
        self._t_prev_ns = t_ns
        self._y_prev = y

    def result(self) -> float:
        if self._nan or self._t_low_ns is None or self._t_high_ns is None:
            return NAN
        return (self._t_high_ns - self._t_low_ns) / 1e9

    def note(self) -> str:
        if self._nan or not self._n:
            return self._missing()
        if self._started_above:
            return f"already past {_fmt(100 * self._low)} % of the step at the window start"
        if self._t_low_ns is None:
            return f"never reached {_fmt(100 * self._low)} % of the step"
        if self._t_high_ns is None:
            return f"never reached {_fmt(100 * self._high)} % of the step"
        return ""


class SettlingTime(_Samples):
    """Time from the window start (the first sample: start it at the step) to the last entry into
    the band ``final ± band_frac * |final - initial|`` [s] (``± band_frac * |final|`` without
    ``initial``), interpolated between samples; 0 if never outside; NaN if outside at the end.
    """

    kind = "settling_time"
    inputs = ("value",)
    result_unit = "s"

    def __init__(
        self,
        *,
        final: float,
        band_frac: float = 0.02,
        initial: float | None = None,
        pos: SourcePos | None = None,
    ) -> None:
        super().__init__()
        self._final = _number(final, "final", self.kind, pos)
        frac = _number(band_frac, "band_frac", self.kind, pos)
        if initial is None:
            reference = abs(self._final)
        else:
            x0, _ = _step(initial, final, self.kind, pos)
            reference = abs(self._final - x0)
        if frac <= 0.0 or frac * reference <= 0.0:
            raise _error(
                pos, self.kind,
                f'Expected a band wider than 0, but got band_frac {_fmt(frac)} of {_fmt(reference)}'
                + ("" if initial is not None else ' (|final|; give "initial" for a step to 0)') + ".",
            )
        self._band = frac * reference
        self._t_first_ns = 0
        self._t_prev_ns = 0
        self._prev = NAN
        self._inside = False
        self._t_entered_ns = NAN  # interpolated time of the last entry into the band

    def update(self, t_ns: int, value: float) -> None:
        """Take ``value`` [signal unit] at schedule time ``t_ns`` [ns]."""
        self._n += 1
        if value != value:
            self._nan += 1
            return
        inside = abs(value - self._final) <= self._band
        if self._n - self._nan == 1:
            self._t_first_ns = t_ns
            self._t_entered_ns = float(t_ns)
        elif inside and not self._inside:
            edge = self._final + self._band if self._prev > self._final else self._final - self._band
            self._t_entered_ns = _crossing_ns(self._t_prev_ns, self._prev, t_ns, value, edge)
        self._inside = inside
        self._t_prev_ns = t_ns
        self._prev = value

    def result(self) -> float:
        if self._nan or not self._n or not self._inside:
            return NAN
        return (self._t_entered_ns - self._t_first_ns) / 1e9

    def note(self) -> str:
        if self._nan or not self._n:
            return self._missing()
        if not self._inside:
            return f"outside the band {_fmt(self._final)} ± {_fmt(self._band)} at the window end"
        return ""


class Overshoot(_Samples):
    """How far a step response from ``initial`` to ``final`` [signal unit] went past ``final``, in
    % of the step ``|final - initial|`` [%]; 0 if it never passed ``final``.
    """

    kind = "overshoot"
    inputs = ("value",)
    result_unit = "%"

    def __init__(self, *, initial: float, final: float, pos: SourcePos | None = None) -> None:
        super().__init__()
        initial_, self._final = _step(initial, final, self.kind, pos)
        self._span = self._final - initial_
        self._peak = 0.0  # largest (value - final) / span seen, 0 until it passes final

    def update(self, t_ns: int, value: float) -> None:
        """Take ``value`` [signal unit] at schedule time ``t_ns`` [ns]."""
        self._n += 1
        if value != value:
            self._nan += 1
            return
        past = (value - self._final) / self._span
        if past > self._peak:
            self._peak = past

    def result(self) -> float:
        if self._nan or not self._n:
            return NAN
        return 100.0 * self._peak


CYCLE_STATS = ("mean", "min", "max", "jitter", "std")
"""The statistics :class:`CycleStats` can give."""


class CycleStats(Measurement):
    """The period of a message as received [s], from the cycle times at which a value fed changed
    (feed its alive counter, or a received-frames counter: one that changes with every frame).

    ``stat`` selects :meth:`result`: ``"mean"``, ``"min"``, ``"max"``, ``"jitter"`` (max - min)
    or ``"std"`` (population standard deviation) of the periods; all are also properties. Periods
    are between consecutive changes, so they are multiples of the loop period. NaN samples (no
    value) are skipped. Exact: integer sums of the periods [ns].
    """

    kind = "cycle_stats"
    inputs = ("value",)
    result_unit = "s"

    def __init__(self, *, stat: str = "mean", pos: SourcePos | None = None) -> None:
        if stat not in CYCLE_STATS:
            raise _error(pos, self.kind, f'Expected "stat" one of {", ".join(CYCLE_STATS)}, but got {stat!r}.')
        self._stat = stat
        self._prev = NAN
        self._t_last_ns: int | None = None  # the last change
        self._t_first_ns = 0  # the first change
        self._periods = 0
        self._sum_sq_ns2 = 0  # Python int: exact
        self._min_ns = 0
        self._max_ns = 0

    def update(self, t_ns: int, value: float) -> None:
        """Take ``value`` (a counter or signal of the message) at schedule time ``t_ns`` [ns]."""
        if value != value:
            return
        if self._prev != self._prev:
            self._prev = value  # the reference: its frame came before the window
            return
        if value == self._prev:
            return
        self._prev = value
        if self._t_last_ns is None:
            self._t_first_ns = t_ns
        else:
            period = t_ns - self._t_last_ns
            if not self._periods or period < self._min_ns:
                self._min_ns = period
            if not self._periods or period > self._max_ns:
                self._max_ns = period
            self._periods += 1
            self._sum_sq_ns2 += period * period
        self._t_last_ns = t_ns

    @property
    def periods(self) -> int:
        """Number of complete periods seen."""
        return self._periods

    @property
    def mean_s(self) -> float:
        """Mean period [s] (NaN before two changes)."""
        if not self._periods or self._t_last_ns is None:
            return NAN
        return (self._t_last_ns - self._t_first_ns) / self._periods / 1e9

    @property
    def min_s(self) -> float:
        """Shortest period [s]."""
        return self._min_ns / 1e9 if self._periods else NAN

    @property
    def max_s(self) -> float:
        """Longest period [s]."""
        return self._max_ns / 1e9 if self._periods else NAN

    @property
    def jitter_s(self) -> float:
        """Longest minus shortest period [s]."""
        return (self._max_ns - self._min_ns) / 1e9 if self._periods else NAN

    @property
    def std_s(self) -> float:
        """Population standard deviation of the periods [s]."""
        if not self._periods or self._t_last_ns is None:
            return NAN
        n = self._periods
        total = self._t_last_ns - self._t_first_ns
        variance_ns2 = (n * self._sum_sq_ns2 - total * total) / (n * n)  # exact numerator
        return math.sqrt(max(variance_ns2, 0.0)) / 1e9

    def result(self) -> float:
        stat: float = getattr(self, f"{self._stat}_s")
        return stat

    def note(self) -> str:
        if self._periods:
            return ""
        if self._t_last_ns is None:
            return "the value never changed (no frame seen)"
        return "the value changed only once (no complete period)"


KINDS: Mapping[str, type[Measurement]] = {
    cls.kind: cls
    for cls in (
        ValueAt, Minimum, Maximum, PeakToPeak, Mean, Rms, TimeBetween, RiseTime, SettlingTime,
        Overshoot, RmsError, MaxError, Count, CycleStats,
    )
}
"""Every measurement kind by its name in sequences (``kind:``)."""


def create(kind: str, params: Mapping[str, object], pos: SourcePos | None = None) -> Measurement:
    """A new measurement of ``kind`` with keyword ``params`` (e.g. ``{"initial": 0, "final": 20}``);
    an unknown kind or parameter, a missing or mistyped one is a :class:`SequenceError` at ``pos``.
    """
    cls = KINDS.get(kind)
    if cls is None:
        raise _error(pos, "measurement", f'Expected kind one of {", ".join(KINDS)}, but got "{kind}".')
    accepted = {
        name: p for name, p in inspect.signature(cls.__init__).parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY and name != "pos"
    }
    for name in params:
        if name not in accepted:
            known = ", ".join(accepted) or "none"
            raise _error(pos, kind, f'Expected parameters {known}, but got "{name}".')
    for name, p in accepted.items():
        if p.default is inspect.Parameter.empty and name not in params:
            raise _error(pos, kind, f'Expected parameter "{name}", but it is missing.')
    return cast(Callable[..., Measurement], cls)(**params, pos=pos)


# ------------------------------------------------------------------------------------- the spec


@dataclass(frozen=True)
class MeasurementSpec:
    """A measurement's definition: ``name`` (unique in its case), ``kind`` (a key of
    :data:`KINDS`), ``unit`` of its value (time kinds: "s", overshoot: "%"; filled in when ""),
    ``limits``, ``doc`` (what it checks, one line). ``pos`` (keyword only) places errors.
    """

    name: str
    kind: str
    unit: str = ""
    limits: Limits = field(default_factory=Limits)
    doc: str = ""
    pos: SourcePos | None = field(default=None, compare=False, kw_only=True)

    def __post_init__(self) -> None:
        what = f'measurement "{self.name}"'
        if not isinstance(self.name, str) or not self.name.strip() or not self.name.isprintable():
            raise _error(self.pos, "measurement", f"Expected a name (printable, not empty), but got {self.name!r}.")
        cls = KINDS.get(self.kind)
        if cls is None:
            raise _error(self.pos, what, f'Expected kind one of {", ".join(KINDS)}, but got "{self.kind}".')
        if cls.result_unit is not None:
            if self.unit == "":
                object.__setattr__(self, "unit", cls.result_unit)
            elif self.unit != cls.result_unit:
                raise _error(self.pos, what, f'Expected unit "{cls.result_unit}" for kind {self.kind}, but got "{self.unit}".')

    def judge(
        self,
        value: float,
        *,
        t_start_ns: int,
        t_end_ns: int,
        step: int = NO_STEP,
        message: str = "",
    ) -> MeasurementRecord:
        """The record of ``value`` [``unit``] taken over ``t_start_ns``..``t_end_ns`` [ns] in step
        index ``step``, with its verdict from the limits; ``message``: e.g. ``Measurement.note()``.
        """
        return MeasurementRecord(
            name=self.name,
            value=value,
            unit=self.unit,
            limits=self.limits.describe(),
            verdict=self.limits.check(value),
            t_start_ns=t_start_ns,
            t_end_ns=t_end_ns,
            step=step,
            message=message,
        )


__all__ = [
    "CYCLE_STATS",
    "KINDS",
    "Count",
    "CycleStats",
    "Limits",
    "MaxError",
    "Maximum",
    "Mean",
    "Measurement",
    "MeasurementSpec",
    "Minimum",
    "Overshoot",
    "PeakToPeak",
    "RiseTime",
    "Rms",
    "RmsError",
    "SettlingTime",
    "TimeBetween",
    "ValueAt",
    "create",
]
