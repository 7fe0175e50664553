"""Run-time faults and overrides: what a bench fault injector does to the frames of one message.

A :class:`Fault` says *what* happens to a message (or to every message of a sender); *when* is the
:class:`FaultHandle` that :meth:`rig.loop.Rig.inject` returns (from ``at_ns`` until ``until_ns`` or
:meth:`FaultHandle.clear`). A fault acts at transmit time on a message a role of this process sends
(the owning node keeps computing; the override wins until cleared), or on frames from outside as
they cross a gateway role. Its start and end are logged as events ``fault`` / ``fault_end``.

Three narrow hooks, one per layer of a frame, each a no-op on the base class:

- :meth:`Fault.override` (signal faults): the physical value of ``signal`` before encoding;
  ``set``, ``ramp``, ``stuck``, ``offset``, ``scale``, ``noise``. The result is clamped into the
  signal's DBC range (a node never sees a value its DBC does not allow).
- :meth:`Fault.counter` (E2E counter faults): the counter the frame carries and the next one;
  ``counter_freeze``, ``counter_skip``, ``counter_repeat``.
- :meth:`Fault.frames` (frame faults): the encoded frame -> the frames sent and their delay;
  ``drop`` (encoded, lost: the counter advances), ``delay``, ``repeat``, ``corrupt_crc``.

``silent`` makes the sender stop sending the message (nothing encoded: the counter stops), or every
message of a DBC sender / role (``sender:``).
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

from rig.errors import ConfigError, RunError

#: a frame to send: delay after its cycle [ns], payload
Frames = list[tuple[int, bytes]]


@dataclass(frozen=True)
class FaultTarget:
    """What a fault is checked against when it is bound: the message, its signals and ranges."""

    message: str
    signals: Mapping[str, tuple[float, float]]  # name -> DBC physical range
    e2e_signals: tuple[str, ...]  # CRC and counter signal names ("" when the message has no E2E)
    has_e2e: bool


@dataclass(frozen=True)
class Fault:
    """Base of fault kinds: the message it acts on (``message``) or, for ``silent``, a sender."""

    KIND: ClassVar[str] = ""
    SIGNAL: ClassVar[bool] = False  # acts on one signal's value
    COUNTER: ClassVar[bool] = False  # acts on the E2E counter
    FRAME: ClassVar[bool] = False  # acts on the encoded frame
    SILENT: ClassVar[bool] = False  # the sender does not send

    message: str | None = None

    def describe(self) -> str:
        params = ", ".join(f"{f.name}={getattr(self, f.name)!r}" for f in fields(self)
                           if f.name != "message" and getattr(self, f.name) is not None)
        on = f' on "{self.message}"' if self.message else ""
        return f"{self.KIND}{on}" + (f" ({params})" if params else "")

    def check(self, target: FaultTarget, where: str) -> None:
        """Raise one ConfigError line when this fault cannot act on ``target``."""
        if (self.COUNTER or isinstance(self, CorruptCrc)) and not target.has_e2e:
            raise ConfigError(f'{where}: fault "{self.KIND}" needs E2E protection, but message '
                              f'"{target.message}" has no CRC/counter signals.')

    def override(self, value: float, state: dict[str, Any], t_ns: int) -> float:
        """The value sent instead of ``value`` (physical, the signal's unit) at schedule time ``t_ns``."""
        return value

    def counter(self, counter: int, state: dict[str, Any]) -> tuple[int, int]:
        """(counter this frame carries, counter of the next frame) given the one it would carry."""
        return counter, counter + 1

    def frames(self, data: bytes, crc_byte: int | None, state: dict[str, Any]) -> Frames:
        """The frames sent for the encoded ``data``: [(delay_ns, payload), ...]."""
        return [(0, data)]


# ------------------------------------------------------------------ signal faults
@dataclass(frozen=True)
class _SignalFault(Fault):
    SIGNAL: ClassVar[bool] = True
    signal: str = ""

    def check(self, target: FaultTarget, where: str) -> None:
        super().check(target, where)
        if self.signal not in target.signals:
            raise ConfigError(f'{where}: unknown signal "{self.signal}" in message "{target.message}" '
                              f'(signals: {", ".join(target.signals)}).')
        if self.signal in target.e2e_signals:
            raise ConfigError(f'{where}: signal "{self.signal}" is E2E protection; use a counter or CRC fault.')

    @staticmethod
    def _in_range(value: float, name: str, target: FaultTarget, signal: str, where: str) -> None:
        lo, hi = target.signals[signal]
        if not math.isfinite(value):
            raise ConfigError(f"{where}: {name} must be a finite number, but got {value}.")
        if value < lo:
            raise ConfigError(f'{where}: Expected signal "{signal}" value greater than or equal to {lo:g} '
                              f'in message "{target.message}", but got {value:g}.')
        if value > hi:
            raise ConfigError(f'{where}: Expected signal "{signal}" value less than or equal to {hi:g} '
                              f'in message "{target.message}", but got {value:g}.')


@dataclass(frozen=True)
class SetValue(_SignalFault):
    """``signal`` forced to ``value`` [signal unit]."""

    KIND: ClassVar[str] = "set"
    value: float = 0.0

    def describe(self) -> str:
        return f'set {self.signal}={self.value:g} on "{self.message}"'

    def check(self, target: FaultTarget, where: str) -> None:
        super().check(target, where)
        self._in_range(self.value, "value", target, self.signal, where)

    def override(self, value: float, state: dict[str, Any], t_ns: int) -> float:
        return self.value


@dataclass(frozen=True)
class Ramp(_SignalFault):
    """``signal`` ramps linearly from its value at the start to ``to`` [signal unit] over ``over_s`` [s]."""

    KIND: ClassVar[str] = "ramp"
    to: float = 0.0
    over_s: float = 1.0

    def check(self, target: FaultTarget, where: str) -> None:
        super().check(target, where)
        self._in_range(self.to, "to", target, self.signal, where)
        if not (math.isfinite(self.over_s) and self.over_s > 0):
            raise ConfigError(f"{where}: over_s must be greater than 0, but got {self.over_s}.")

    def override(self, value: float, state: dict[str, Any], t_ns: int) -> float:
        if "v0" not in state:
            state["v0"], state["t0"] = value, t_ns
        frac = min(1.0, (t_ns - state["t0"]) / (self.over_s * 1e9))
        return float(state["v0"] + (self.to - state["v0"]) * frac)


@dataclass(frozen=True)
class Stuck(_SignalFault):
    """``signal`` stuck at the value it had when the fault started."""

    KIND: ClassVar[str] = "stuck"

    def override(self, value: float, state: dict[str, Any], t_ns: int) -> float:
        return float(state.setdefault("v", value))


@dataclass(frozen=True)
class Offset(_SignalFault):
    """``signal`` + ``offset`` [signal unit]."""

    KIND: ClassVar[str] = "offset"
    offset: float = 0.0

    def override(self, value: float, state: dict[str, Any], t_ns: int) -> float:
        return value + self.offset


@dataclass(frozen=True)
class Scale(_SignalFault):
    """``signal`` x ``factor`` [-]."""

    KIND: ClassVar[str] = "scale"
    factor: float = 1.0

    def override(self, value: float, state: dict[str, Any], t_ns: int) -> float:
        return value * self.factor


@dataclass(frozen=True)
class Noise(_SignalFault):
    """``signal`` + Gaussian noise of standard deviation ``sigma`` [signal unit], seeded: repeatable."""

    KIND: ClassVar[str] = "noise"
    sigma: float = 0.0
    seed: int = 0

    def check(self, target: FaultTarget, where: str) -> None:
        super().check(target, where)
        if not (math.isfinite(self.sigma) and self.sigma >= 0):
            raise ConfigError(f"{where}: sigma must be greater than or equal to 0, but got {self.sigma}.")

    def override(self, value: float, state: dict[str, Any], t_ns: int) -> float:
        rng = state.get("rng")
        if rng is None:
            rng = state["rng"] = random.Random(self.seed)
        return value + rng.gauss(0.0, self.sigma)


# ------------------------------------------------------------------ counter faults
@dataclass(frozen=True)
class CounterFreeze(Fault):
    """Every frame carries the counter of the first faulty frame (the receiver sees REPEATED)."""

    KIND: ClassVar[str] = "counter_freeze"
    COUNTER: ClassVar[bool] = True

    def counter(self, counter: int, state: dict[str, Any]) -> tuple[int, int]:
        frozen = int(state.setdefault("frozen", counter))
        return frozen, frozen + 1  # after the clear the sequence goes on from the frozen value


@dataclass(frozen=True)
class CounterSkip(Fault):
    """Each frame's counter jumps ``by`` extra values (the receiver sees WRONG_SEQUENCE beyond its delta)."""

    KIND: ClassVar[str] = "counter_skip"
    COUNTER: ClassVar[bool] = True
    by: int = 1

    def check(self, target: FaultTarget, where: str) -> None:
        super().check(target, where)
        if self.by < 1:
            raise ConfigError(f"{where}: by must be greater than or equal to 1, but got {self.by}.")

    def counter(self, counter: int, state: dict[str, Any]) -> tuple[int, int]:
        return counter + self.by, counter + self.by + 1


@dataclass(frozen=True)
class CounterRepeat(Fault):
    """Every other frame repeats the previous frame's counter with new data (REPEATED: data lost)."""

    KIND: ClassVar[str] = "counter_repeat"
    COUNTER: ClassVar[bool] = True

    def counter(self, counter: int, state: dict[str, Any]) -> tuple[int, int]:
        state["odd"] = not state.get("odd", False)
        if state["odd"]:
            return counter, counter + 1
        return counter - 1, counter


# ------------------------------------------------------------------ frame faults
@dataclass(frozen=True)
class Drop(Fault):
    """The frame is lost on the bus (the sender encoded it: its counter advanced)."""

    KIND: ClassVar[str] = "drop"
    FRAME: ClassVar[bool] = True

    def frames(self, data: bytes, crc_byte: int | None, state: dict[str, Any]) -> Frames:
        return []


@dataclass(frozen=True)
class Delay(Fault):
    """The frame arrives ``ms`` [ms] late (frames keep their order)."""

    KIND: ClassVar[str] = "delay"
    FRAME: ClassVar[bool] = True
    ms: float = 0.0

    def check(self, target: FaultTarget, where: str) -> None:
        super().check(target, where)
        if not (math.isfinite(self.ms) and self.ms >= 0):
            raise ConfigError(f"{where}: ms must be greater than or equal to 0, but got {self.ms}.")

    def frames(self, data: bytes, crc_byte: int | None, state: dict[str, Any]) -> Frames:
        return [(round(self.ms * 1e6), data)]


@dataclass(frozen=True)
class Repeat(Fault):
    """The frame is sent ``count`` extra times back to back (same bytes: REPEATED at the receiver)."""

    KIND: ClassVar[str] = "repeat"
    FRAME: ClassVar[bool] = True
    count: int = 1

    def check(self, target: FaultTarget, where: str) -> None:
        super().check(target, where)
        if not 1 <= self.count <= 100:
            raise ConfigError(f"{where}: count must be from 1 to 100, but got {self.count}.")

    def frames(self, data: bytes, crc_byte: int | None, state: dict[str, Any]) -> Frames:
        return [(0, data)] * (self.count + 1)


@dataclass(frozen=True)
class CorruptCrc(Fault):
    """The frame is sent with a wrong E2E CRC (CRC byte inverted)."""

    KIND: ClassVar[str] = "corrupt_crc"
    FRAME: ClassVar[bool] = True

    def frames(self, data: bytes, crc_byte: int | None, state: dict[str, Any]) -> Frames:
        if crc_byte is None:
            return [(0, data)]
        b = bytearray(data)
        b[crc_byte] ^= 0xFF
        return [(0, bytes(b))]


# ------------------------------------------------------------------ silence
@dataclass(frozen=True)
class Silent(Fault):
    """The sender stops sending: ``message``, or every message of ``sender`` (a DBC node or a role)."""

    KIND: ClassVar[str] = "silent"
    SILENT: ClassVar[bool] = True
    sender: str | None = None

    def describe(self) -> str:
        return f'silent sender "{self.sender}"' if self.sender else f'silent "{self.message}"'


FAULT_KINDS: dict[str, type[Fault]] = {
    k.KIND: k for k in (SetValue, Ramp, Stuck, Offset, Scale, Noise, CounterFreeze, CounterSkip, CounterRepeat,
                        Drop, Delay, Repeat, CorruptCrc, Silent)
}

def make_fault(kind: str, params: Mapping[str, Any], where: str) -> Fault:
    """A fault from its kind name and keyword parameters (config keys), checked for types."""
    cls = FAULT_KINDS.get(kind)
    if cls is None:
        raise ConfigError(f'{where}: unknown fault kind "{kind}" (known: {", ".join(FAULT_KINDS)}).')
    allowed = {f.name: f for f in fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in params.items():
        name = key
        f = allowed.get(name)
        if f is None:
            keys = sorted(allowed)
            raise ConfigError(f'{where}: fault "{kind}" has no parameter "{key}" (has: {", ".join(keys)}).')
        kwargs[name] = _typed(value, f.type, key, where)
    for required in ("signal",):
        if required in allowed and not kwargs.get(required):
            raise ConfigError(f'{where}: fault "{kind}" names the signal it acts on ("signal").')
    if cls is Silent:
        if bool(kwargs.get("message")) == bool(kwargs.get("sender")):
            raise ConfigError(f'{where}: fault "silent" names either a message or a sender.')
    elif not kwargs.get("message"):
        raise ConfigError(f'{where}: fault "{kind}" names the message it acts on ("message").')
    if cls is SetValue and "value" not in kwargs:
        raise ConfigError(f'{where}: fault "set" needs the value it forces ("value").')
    if cls is Ramp and "to" not in kwargs:
        raise ConfigError(f'{where}: fault "ramp" needs its target value ("to").')
    return cls(**kwargs)


def _typed(value: Any, annotation: Any, key: str, where: str) -> Any:
    text = str(annotation)
    if "float" in text:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(f"{where}.{key}: must be a finite number, but got {value!r}.")
        return float(value)
    if "int" in text:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}.{key}: must be a whole number, but got {value!r}.")
        return value
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where}.{key}: must be a name, but got {value!r}.")
    return value


@dataclass(eq=False)
class FaultHandle:
    """An injected fault: active from ``at_ns`` until ``until_ns`` (schedule time) or :meth:`clear`.

    ``where`` names the role(s) the fault acts in. ``started``/``ended`` tell whether the loop has
    applied it and whether it is over; ``state`` is the fault's own memory (ramp start, seeded RNG).
    """

    fault: Fault
    at_ns: int
    until_ns: int | None
    where: tuple[str, ...] = ()
    started: bool = False
    ended: bool = False
    state: dict[str, Any] = field(default_factory=dict)
    _clear: Callable[[FaultHandle], None] | None = None

    def active(self, t_ns: int) -> bool:
        return self.at_ns <= t_ns and (self.until_ns is None or t_ns < self.until_ns) and not self.ended

    def clear(self) -> None:
        """End the fault now (the next frame is sent normally); safe to call twice."""
        if self._clear is not None and not self.ended:
            self._clear(self)

    def __enter__(self) -> FaultHandle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.clear()


def apply_values(handles: list[FaultHandle], values: dict[str, Any], ranges: Mapping[str, tuple[float, float]],
                 t_ns: int) -> dict[str, Any]:
    """A copy of ``values`` with the active signal faults applied, clamped into the DBC ranges."""
    out = dict(values)
    for h in handles:
        f = h.fault
        if f.SIGNAL:
            name = f.signal  # type: ignore[attr-defined]
            v = f.override(float(out[name]), h.state, t_ns)
            lo, hi = ranges[name]
            if v != v:
                raise RunError(f'fault {f.describe()}: produced NaN for signal "{name}".')
            out[name] = lo if v < lo else hi if v > hi else v
    return out


def apply_counter(handles: list[FaultHandle], counter: int, modulo: int) -> tuple[int, int]:
    """(counter sent, next counter) after the active counter faults, modulo ``modulo``."""
    sent, nxt = counter, counter + 1
    for h in handles:
        if h.fault.COUNTER:
            sent, nxt = h.fault.counter(sent, h.state)
    return sent % modulo, nxt % modulo


def apply_frames(handles: list[FaultHandle], data: bytes, crc_byte: int | None) -> Frames:
    """The frames sent for ``data`` after the active frame faults, in injection order."""
    out: Frames = [(0, data)]
    for h in handles:
        if h.fault.FRAME:
            nxt: Frames = []
            for delay, payload in out:
                nxt.extend((delay + d, p) for d, p in h.fault.frames(payload, crc_byte, h.state))
            out = nxt
    return out
