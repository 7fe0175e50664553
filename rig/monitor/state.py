"""What the monitor shows, fed by a source's updates: pure, no Textual, bounded memory.

:class:`MonitorState` takes the updates of :mod:`rig.monitor.source` (:meth:`MonitorState.apply`)
and answers :meth:`MonitorState.screen` with named rows the app draws:

* per message (every message a frame, a value or an event named): its **rate** [Hz] over the last
  :data:`RATE_WINDOW_NS` (2 s) against the DBC cycle time (``GenMsgCycleTime`` [ms]), the frame
  count, frames unfit for the message (wrong length), the **E2E** status (the worst latest E2E
  state over the roles that receive it: VALID green, INIT / NODATA yellow, INVALID red), the
  **timeout** status (red from a ``timeout`` event until its ``timeout_end``; ``ok`` once frames of a
  message with a cycle time came) and the latest decoded values with their DBC units;
* node values (``/nodes/<node>``), the loop statistics (``/rig/stats``), the last
  :data:`EVENTS_MAX` events (newest last) and, from a bus source, the unknown ids and bad frames.

The rate is measured from the receive times of the frames in the window: ``(n - 1) / span`` with
``span`` from the first to the last frame, plus the part of the silence since the last frame that
exceeds one mean period (so a message that stops decays to 0 instead of holding its rate); with one
frame in the window, ``1 / window``. A rate within 0.8..1.25 of ``1000 / cycle_time_ms`` is green,
else yellow. Everything from a source is untrusted: names and texts lose control characters and are
cut (:data:`TEXT_MAX`), and the rows, nodes, values per row and events are bounded.
"""

from __future__ import annotations

import enum
import math
import unicodedata
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from rig.monitor.source import (
    BusCounters,
    CatalogUpdate,
    EndUpdate,
    EventUpdate,
    FramesSeen,
    MessageInfo,
    NodeUpdate,
    RunUpdate,
    SignalsUpdate,
    StatsUpdate,
    Tick,
    Update,
    Value,
)

__all__ = [
    "EVENTS_MAX",
    "MESSAGES_MAX",
    "NODES_MAX",
    "RATE_TIMES_MAX",
    "RATE_WINDOW_NS",
    "TEXT_MAX",
    "VALUES_MAX",
    "Cell",
    "EventLine",
    "Level",
    "MessageRow",
    "MonitorState",
    "NodeRow",
    "Screen",
    "StatsView",
    "ValueCell",
    "clean_text",
    "format_value",
]

#: the rate's sliding window [ns]
RATE_WINDOW_NS = 2_000_000_000
#: receive times kept per message (a flood of one id is measured over its last ones)
RATE_TIMES_MAX = 4096
#: events kept (newest last)
EVENTS_MAX = 200
#: messages and nodes listed at most; more names from a source are counted in ``names_dropped``
MESSAGES_MAX = 2048
NODES_MAX = 256
#: values kept per message or node
VALUES_MAX = 64
#: characters of a name or a text kept
TEXT_MAX = 240
#: units that say "no unit" (not shown)
_NO_UNIT = frozenset({"", "-"})
#: a rate is green within these factors of the DBC's
RATE_OK_LOW, RATE_OK_HIGH = 0.8, 1.25


class Level(enum.Enum):
    """How a status is coloured: NONE plain, OK green, DEGRADED yellow, BAD red."""

    NONE = 0
    OK = 1
    DEGRADED = 2
    BAD = 3


@dataclass(frozen=True, slots=True)
class Cell:
    """A status text and its colour."""

    text: str
    level: Level = Level.NONE


@dataclass(frozen=True, slots=True)
class ValueCell:
    """One signal or port: its name and the value with its unit, as text."""

    name: str
    text: str


@dataclass(frozen=True, slots=True)
class MessageRow:
    """One message's line: ``rate`` [Hz], ``cycle_ms`` from the DBC (None: none), counts, statuses."""

    name: str
    frame_id: int | None
    rate: Cell
    cycle_ms: int | None
    count: int
    bad: int
    e2e: Cell
    timeout: Cell
    values: tuple[ValueCell, ...]


@dataclass(frozen=True, slots=True)
class NodeRow:
    """One node's latest port values."""

    node: str
    values: tuple[ValueCell, ...]


@dataclass(frozen=True, slots=True)
class StatsView:
    """The loop statistics (``/rig/stats``): p99 lateness of the last window and the worst [us]."""

    cycles: int
    lateness_p99_us: float
    worst_p99_us: float
    overruns: int
    e2e_errors: int
    timeouts: int
    frames_in: int
    frames_out: int
    final: bool


@dataclass(frozen=True, slots=True)
class EventLine:
    """One event: the source's time of it [ns], kind, text, colour."""

    t_ns: int
    kind: str
    text: str
    level: Level


@dataclass(frozen=True, slots=True)
class Screen:
    """Everything the app draws once (a snapshot)."""

    run: str
    status: Cell
    messages: tuple[MessageRow, ...]
    nodes: tuple[NodeRow, ...]
    stats: StatsView | None
    events: tuple[EventLine, ...]
    traffic: str
    dropped: int


def clean_text(text: object, limit: int = TEXT_MAX) -> str:
    """``text`` as one printable line of at most ``limit`` characters (controls become spaces)."""
    s = text if isinstance(text, str) else str(text)
    if len(s) > limit * 4:
        s = s[: limit * 4]
    if not s.isprintable():
        s = "".join(c if c.isprintable() and unicodedata.category(c) != "Cc" else " " for c in s)
    return s if len(s) <= limit else s[: limit - 1] + "…"


def format_value(value: Value, unit: str = "") -> str:
    """A value as shown: floats to 6 significant digits, then the unit; None as ``-``."""
    if value is None:
        text = "-"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, int):
        text = str(value)
    elif isinstance(value, float):
        text = f"{value:.6g}" if math.isfinite(value) else str(value)
    else:
        text = clean_text(value, 40)
    return f"{text} {unit}" if unit and value is not None and not isinstance(value, str) else text


_E2E_LEVEL = {"VALID": Level.OK, "INIT": Level.DEGRADED, "NODATA": Level.DEGRADED, "INVALID": Level.BAD}
_EVENT_LEVEL = {
    "timeout": Level.BAD, "error": Level.BAD, "invalid": Level.BAD, "rx_error": Level.BAD,
    "bad_frame": Level.BAD, "id_conflict": Level.BAD, "send_error": Level.BAD,
    "fault": Level.DEGRADED, "fault_end": Level.DEGRADED, "overrun": Level.DEGRADED,
    "extra_frame": Level.DEGRADED, "warning": Level.DEGRADED,
    "timeout_end": Level.OK, "stop": Level.NONE,
}


@dataclass
class _Message:
    info: MessageInfo | None
    count: int = 0
    bad: int = 0
    times: deque[int] = field(default_factory=lambda: deque(maxlen=RATE_TIMES_MAX))
    values: dict[str, Value] = field(default_factory=dict)
    timed_out: set[str] = field(default_factory=set)  # roles it timed out for
    e2e: dict[str, str] = field(default_factory=dict)  # role -> latest E2E state


def _rate_hz(times: deque[int], now_ns: int, window_ns: int) -> float:
    start = now_ns - window_ns
    while times and times[0] <= start:
        times.popleft()
    n = len(times)
    if n == 0:
        return 0.0
    if n == 1:
        return 1e9 / window_ns
    first, last = times[0], times[-1]
    span = float(last - first)
    if span <= 0:
        return n * 1e9 / window_ns
    mean = span / (n - 1)
    silence = now_ns - last
    if silence > mean:
        span += silence - mean
    return (n - 1) * 1e9 / span


class MonitorState:
    """The monitor's model: apply updates, ask for a :class:`Screen` (see the module docstring)."""

    def __init__(self, source: str = "", *, window_ns: int = RATE_WINDOW_NS) -> None:
        self.source = source
        self.window_ns = window_ns
        self.now_ns = 0
        self.run: RunUpdate | None = None
        self.ended = ""
        self.names_dropped = 0
        self._catalog: dict[str, MessageInfo] = {}
        self._units: dict[str, dict[str, str]] = {}  # message -> signal -> unit
        self._node_units: dict[str, dict[str, str]] = {}
        self._messages: dict[str, _Message] = {}
        self._nodes: dict[str, dict[str, Value]] = {}
        self._stats: StatsView | None = None
        self._worst_p99 = 0.0
        self._events: deque[EventLine] = deque(maxlen=EVENTS_MAX)
        self._counters: BusCounters | None = None
        self._baseline: BusCounters | None = None
        self.dropped = 0  # updates the queue dropped (set by the app)

    # ------------------------------------------------------------------ updates
    def apply_all(self, updates: Iterable[Update]) -> None:
        for update in updates:
            self.apply(update)

    def apply(self, update: Update) -> None:
        """Take one update into the state."""
        if isinstance(update, FramesSeen):
            m = self._message(update.message)
            if m is not None:
                m.count += update.count
                m.bad += update.bad
                m.times.extend(update.times_ns)
                if update.times_ns and update.times_ns[-1] > self.now_ns:
                    self.now_ns = update.times_ns[-1]
        elif isinstance(update, SignalsUpdate):
            m = self._message(update.message)
            if m is not None:
                _merge(m.values, update.values)
        elif isinstance(update, Tick):
            self.now_ns = max(self.now_ns, update.now_ns)
        elif isinstance(update, EventUpdate):
            self._event(update)
        elif isinstance(update, NodeUpdate):
            node = clean_text(update.node)
            values = self._nodes.get(node)
            if values is None:
                if len(self._nodes) >= NODES_MAX:
                    self.names_dropped += 1
                    return
                values = self._nodes[node] = {}
            _merge(values, update.values)
        elif isinstance(update, StatsUpdate):
            self._stats_update(update)
        elif isinstance(update, CatalogUpdate):
            for info in update.messages:
                self._catalog[info.name] = info
                self._units[info.name] = {s.name: s.unit for s in info.signals if s.unit not in _NO_UNIT}
                m = self._messages.get(info.name)
                if m is not None:
                    m.info = info
            for node_info in update.nodes:
                self._node_units[node_info.node] = {k: v for k, v in node_info.units.items() if v not in _NO_UNIT}
        elif isinstance(update, RunUpdate):
            self.run = update
        elif isinstance(update, BusCounters):
            self._counters = update
        elif isinstance(update, EndUpdate) and not self.ended:
            self.ended = clean_text(update.reason)

    def _message(self, name: str) -> _Message | None:
        m = self._messages.get(name)
        if m is None:
            if len(self._messages) >= MESSAGES_MAX:
                self.names_dropped += 1
                return None
            name = clean_text(name)
            m = self._messages.setdefault(name, _Message(self._catalog.get(name)))
        return m

    def _event(self, e: EventUpdate) -> None:
        kind = clean_text(e.kind, 32)
        level = _EVENT_LEVEL.get(kind, Level.NONE)
        if e.message and kind in ("timeout", "timeout_end", "e2e_state"):
            m = self._message(e.message)
            if m is not None:
                role = e.role
                if kind == "timeout":
                    m.timed_out.add(role)
                elif kind == "timeout_end":
                    m.timed_out.discard(role)
                elif e.state in _E2E_LEVEL:
                    m.e2e[role] = e.state
                    level = _E2E_LEVEL[e.state]
        if e.text:  # a state without a line: its event was rate-limited at the source
            self._events.append(EventLine(e.t_ns, kind, clean_text(e.text), level))

    def _stats_update(self, s: StatsUpdate) -> None:
        if not s.final:
            self._worst_p99 = max(self._worst_p99, s.lateness_p99_us)
        self._stats = StatsView(s.cycles, s.lateness_p99_us, max(self._worst_p99, s.lateness_p99_us),
                                s.overruns, s.e2e_errors, s.timeouts, s.frames_in, s.frames_out, s.final)
        if s.final and not self.ended:
            self.ended = clean_text(f"run ended: {s.stopped_by or '?'}")

    def clear_counters(self) -> None:
        """Key ``c``: frame counts, bad frames, the rate windows and the bus totals start again
        (values, statuses, statistics and events stay)."""
        for m in self._messages.values():
            m.count = 0
            m.bad = 0
            m.times.clear()
        self._baseline = self._counters

    # ------------------------------------------------------------------ the screen
    def screen(self, needle: str = "") -> Screen:
        """A snapshot of what to draw; ``needle``: only messages / signals / nodes / ports whose
        name holds it (case-insensitive)."""
        needle = needle.lower()
        rows = [row for name in sorted(self._messages)
                if (row := self._row(name, self._messages[name], needle)) is not None]
        nodes: list[NodeRow] = []
        for node in sorted(self._nodes):
            values = _cells(self._nodes[node], self._node_units.get(node, {}), needle, node)
            if values is not None:
                nodes.append(NodeRow(node, values))
        return Screen(self._run_text(), self._status(), tuple(rows), tuple(nodes), self._stats,
                      tuple(self._events), self._traffic(), self.dropped)

    def _row(self, name: str, m: _Message, needle: str) -> MessageRow | None:
        values = _cells(m.values, self._units.get(name, {}), needle, name)
        if values is None:
            return None
        info = m.info
        cycle = info.cycle_time_ms if info is not None and info.cycle_time_ms else None
        rate = _rate_hz(m.times, self.now_ns, self.window_ns)
        timed_out = bool(m.timed_out)
        if timed_out:
            rate_cell = Cell(f"{rate:.1f}", Level.BAD)
        elif cycle is not None and m.count:
            expected = 1000.0 / cycle
            ok = RATE_OK_LOW * expected <= rate <= RATE_OK_HIGH * expected
            rate_cell = Cell(f"{rate:.1f}", Level.OK if ok else Level.DEGRADED)
        else:
            rate_cell = Cell(f"{rate:.1f}")
        if timed_out:
            timeout = Cell("TIMEOUT", Level.BAD)
        elif cycle is not None and (m.count or m.times):
            timeout = Cell("ok", Level.OK)
        else:
            timeout = Cell("-")
        if m.e2e:
            state = max(m.e2e.values(), key=lambda s: _E2E_LEVEL[s].value)
            e2e = Cell(state, _E2E_LEVEL[state])
        else:
            e2e = Cell("-" if info is None or info.e2e else "none")
        return MessageRow(name, info.frame_id if info is not None else None, rate_cell, cycle,
                          m.count, m.bad, e2e, timeout, values)

    def _run_text(self) -> str:
        r = self.run
        if r is None:
            return clean_text(self.source)
        return clean_text(f"{self.source} · run {r.name} ({r.clock} clock, {r.period_ns / 1000:g} us, "
                          f"roles {', '.join(r.roles)})")

    def _status(self) -> Cell:
        if self.ended:
            return Cell(self.ended, Level.BAD if "disconnected" in self.ended or "failed" in self.ended
                        else Level.DEGRADED)
        return Cell("receiving", Level.OK)

    def _traffic(self) -> str:
        c = self._counters
        if c is None:
            return ""
        b = self._baseline
        if b is not None:
            c = BusCounters(c.frames - b.frames, c.unknown - b.unknown, c.unknown_ids, c.bad - b.bad,
                            c.decode_errors - b.decode_errors, c.error_frames - b.error_frames)
        ids = " ".join(f"0x{i:X}" for i in c.unknown_ids[:8]) if c.unknown else ""
        more = " ..." if c.unknown and len(c.unknown_ids) > 8 else ""
        return (f"frames {c.frames}  unknown ids {c.unknown}{(' (' + ids + more + ')') if ids else ''}  "
                f"bad frames {c.bad}  decode errors {c.decode_errors}  error frames {c.error_frames}")


def _merge(into: dict[str, Value], values: Mapping[str, Value]) -> None:
    for key, value in values.items():
        if key in into or len(into) < VALUES_MAX:
            into[key] = value


def _cells(values: Mapping[str, Value], units: Mapping[str, str], needle: str,
           owner: str) -> tuple[ValueCell, ...] | None:
    """The value cells (all when ``owner`` matches ``needle``, else the matching ones; None: none)."""
    whole = not needle or needle in owner.lower()
    cells = tuple(ValueCell(clean_text(k, 64), format_value(v, clean_text(units.get(k, ""), 16)))
                  for k, v in values.items() if whole or needle in k.lower())
    if not whole and not cells:
        return None
    return cells
