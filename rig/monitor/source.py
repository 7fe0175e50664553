"""What a monitor source hands to the screen: named update dataclasses, the queue, the base class.

A :class:`Source` reads its input (a rig's live stream, a CAN bus) in its own thread and pushes
updates into an :class:`UpdateQueue`; the app drains the queue on a timer (every 100 ms) in bounded
batches and never blocks on a socket. A source coalesces in its thread before it pushes: frames of
a message are handed over as one :class:`FramesSeen` per flush (their count and receive times),
values as the latest :class:`SignalsUpdate` / :class:`NodeUpdate` per message or node, so what is
queued per flush is bounded by the number of messages, not by the frame rate.

Times are integer nanoseconds: a live source's are the stream's log times (the run's clock, also
virtual time), a bus source's the frames' receive times on the wall clock (epoch ns).
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import TracebackType
from typing import Self

from rig.errors import RigError

#: a received message silent for more than this many cycle times has timed out (the bus source's rule)
TIMEOUT_CYCLES = 3

__all__ = [
    "QUEUE_MAX",
    "BusCounters",
    "CatalogUpdate",
    "EndUpdate",
    "EventUpdate",
    "FramesSeen",
    "MessageInfo",
    "NodeInfo",
    "NodeUpdate",
    "RunUpdate",
    "SignalInfo",
    "SignalsUpdate",
    "Source",
    "SourceError",
    "StatsUpdate",
    "Tick",
    "Update",
    "UpdateQueue",
    "Value",
]

#: a decoded value as shown: number, choice name / text, bool, or None (not finite / not a value)
Value = float | int | str | bool | None

#: updates the queue holds at most; beyond, the oldest are dropped and counted (never reached while
#: the app drains on its timer: a source pushes about one update per message and flush)
QUEUE_MAX = 100_000


class SourceError(RigError):
    """A source cannot be opened (bad bus spec, bad DBC, nothing listening): one line."""


@dataclass(frozen=True, slots=True)
class SignalInfo:
    """One DBC signal: its name and unit (``""`` when the DBC gives none)."""

    name: str
    unit: str


@dataclass(frozen=True, slots=True)
class MessageInfo:
    """One DBC message as the monitor lists it; ``cycle_time_ms`` is ``GenMsgCycleTime`` [ms]."""

    name: str
    frame_id: int
    extended: bool
    cycle_time_ms: int | None
    signals: tuple[SignalInfo, ...]
    e2e: bool


@dataclass(frozen=True, slots=True)
class NodeInfo:
    """A rig node's ports and their units (from the live stream's ``rig://run``)."""

    node: str
    units: Mapping[str, str]


@dataclass(frozen=True, slots=True)
class CatalogUpdate:
    """The messages of the DBC(s) (and the nodes' units): what the rows are, their units, cycles."""

    messages: tuple[MessageInfo, ...]
    nodes: tuple[NodeInfo, ...] = ()


@dataclass(frozen=True, slots=True)
class RunUpdate:
    """The run behind a live stream (``rig://run``); ``period_ns`` the loop period [ns]."""

    name: str
    config: str
    clock: str
    period_ns: int
    roles: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class FramesSeen:
    """Frames of one message since the last flush: ``count`` of them, the receive times [ns] of the
    last ones (at most :data:`rig.monitor.state.RATE_TIMES_MAX`), ``bad`` of them unfit (length)."""

    message: str
    count: int
    times_ns: tuple[int, ...]
    bad: int = 0


@dataclass(frozen=True, slots=True)
class SignalsUpdate:
    """The latest decoded values of one message (``/signals/<Message>``, or the bus's last frame)."""

    message: str
    values: Mapping[str, Value]


@dataclass(frozen=True, slots=True)
class NodeUpdate:
    """The latest values of a rig node's ports (``/nodes/<node>``, live source only)."""

    node: str
    values: Mapping[str, Value]


@dataclass(frozen=True, slots=True)
class StatsUpdate:
    """A ``/rig/stats`` record: counters are run totals; ``lateness_p99_us`` the window's p99 (the
    run's on the final record) [us]; ``final`` the run's last record, ``stopped_by`` why it ended."""

    cycles: int
    lateness_p99_us: float
    overruns: int
    e2e_errors: int
    timeouts: int
    frames_in: int
    frames_out: int
    final: bool = False
    stopped_by: str = ""


@dataclass(frozen=True, slots=True)
class EventUpdate:
    """A rig event (``/rig/events``) or one the bus source raises itself (timeout, E2E state).

    ``message`` / ``role`` name what it is about (``""``: nothing); ``state`` is the E2E state of an
    ``e2e_state`` event (VALID, INIT, NODATA, INVALID)."""

    t_ns: int
    kind: str
    text: str
    message: str = ""
    role: str = ""
    state: str = ""


@dataclass(frozen=True, slots=True)
class BusCounters:
    """Bus source totals since it opened (or the last clear): frames read, frames on ids no DBC
    has (``unknown_ids``: the first few of them), unfit frames, decode errors, error frames."""

    frames: int
    unknown: int
    unknown_ids: tuple[int, ...]
    bad: int
    decode_errors: int
    error_frames: int


@dataclass(frozen=True, slots=True)
class Tick:
    """The source's clock [ns] at a flush: rates are measured over the window ending here."""

    now_ns: int


@dataclass(frozen=True, slots=True)
class EndUpdate:
    """The source has ended: ``reason`` as the header says it (``run ended: duration``,
    ``disconnected``, ``bus error: ...``)."""

    reason: str


Update = (
    CatalogUpdate
    | RunUpdate
    | FramesSeen
    | SignalsUpdate
    | NodeUpdate
    | StatsUpdate
    | EventUpdate
    | BusCounters
    | Tick
    | EndUpdate
)


@dataclass
class UpdateQueue:
    """Thread-safe FIFO of updates between one source thread and the app; never blocks either.

    Holds at most ``maxlen`` updates: beyond, the oldest are dropped and counted in ``dropped``.
    """

    maxlen: int = QUEUE_MAX
    dropped: int = 0
    _items: deque[Update] = field(default_factory=deque, repr=False)
    _lock: threading.Condition = field(default_factory=threading.Condition, repr=False)

    def put(self, update: Update) -> None:
        """Append one update."""
        self.put_many((update,))

    def put_many(self, updates: Iterable[Update]) -> None:
        """Append updates in order (one lock for all of them)."""
        with self._lock:
            items = self._items
            items.extend(updates)
            excess = len(items) - self.maxlen
            if excess > 0:
                for _ in range(excess):
                    items.popleft()
                self.dropped += excess
            self._lock.notify_all()

    def wait(self, timeout_s: float) -> bool:
        """Block until an update is queued or ``timeout_s`` [s] passed; True if one is there."""
        with self._lock:
            return self._lock.wait_for(lambda: bool(self._items), timeout_s)

    def drain(self, max_items: int) -> list[Update]:
        """Up to ``max_items`` updates, oldest first (``[]`` when empty)."""
        with self._lock:
            items = self._items
            n = min(max_items, len(items))
            return [items.popleft() for _ in range(n)]

    def __len__(self) -> int:
        with self._lock:
            return len(self._items)


class Source(ABC):
    """Base of the monitor's sources: :meth:`open` (in the caller's thread: errors before the screen
    shows), :meth:`start` (the reading thread), :meth:`close` (stops and joins it; safe twice).

    Subclasses implement :meth:`_open`, :meth:`_run` (the thread's body: loop until
    :attr:`_stopping` is set, push with :meth:`_push`) and :meth:`_close`.
    """

    #: what the header names, e.g. ``live ws://127.0.0.1:8765`` or ``bus local:x``
    description: str = ""

    def __init__(self) -> None:
        self.updates = UpdateQueue()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._opened = False
        self._closed = False
        #: the one line of an error that ended the thread, else ""
        self.error = ""

    def open(self) -> None:
        """Open the input; raises :class:`SourceError` (one line) when it cannot."""
        self._open()
        self._opened = True

    def start(self) -> None:
        """Start the reading thread (after :meth:`open`)."""
        if not self._opened or self._thread is not None:
            return
        self._thread = threading.Thread(target=self._guarded, name=f"rig-monitor-{type(self).__name__}",
                                        daemon=True)
        self._thread.start()

    def _guarded(self) -> None:
        try:
            self._run()
        except Exception as exc:  # the thread must say why it ended, never die silently
            self.error = f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:300]
            self._push([EndUpdate(f"source failed: {self.error}")])

    def _push(self, updates: Iterable[Update]) -> None:
        self.updates.put_many(updates)

    @property
    def running(self) -> bool:
        """True while the reading thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def close(self) -> None:
        """Stop the thread (waits up to 2 s for it) and close the input; safe twice."""
        if self._closed:
            return
        self._closed = True
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._opened:
            self._close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    @abstractmethod
    def _open(self) -> None: ...

    @abstractmethod
    def _run(self) -> None: ...

    @abstractmethod
    def _close(self) -> None: ...
