"""The monitor reading a CAN bus directly (``rig monitor --bus SPEC --dbc FILE``), as ``cantools
monitor`` does: also a real ECU with no rig running.

The thread reads frames (:meth:`rig.bus.RigBus.recv` / ``drain``, at most :data:`BATCH_FRAMES` at a
time) and per frame does only the small work: the message by id, the length check, the E2E check
(profile 1, :class:`rig.e2e.E2EReceiver` and :class:`rig.e2e_state.E2EStateMachine` with the default
settings, for messages whose DBC layout has ``<Msg>_CRC`` / ``<Msg>_Counter``), the receive time.
Every :data:`FLUSH_NS` (100 ms) it decodes only the latest good frame (the right length, and for an
E2E-protected message a status of :data:`rig.e2e.ACCEPTED`) of each message and hands
the screen one :class:`~rig.monitor.source.FramesSeen` and one
:class:`~rig.monitor.source.SignalsUpdate` per message that had frames, so a flood costs its frames'
small work and never more drawing.

Frames from a bus are untrusted: a frame on an id no DBC has is counted (``unknown ids``), one whose
length is not the message's is counted as bad and not decoded, error frames and remote frames are
counted; nothing a frame holds stops the monitor. A message with a cycle time (``GenMsgCycleTime``)
that was received and then stays silent for more than :data:`TIMEOUT_CYCLES` (3) cycle times
times out (a ``timeout`` event; ``timeout_end`` when it comes again); a message never received is
not listed.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import can

from rig.bus import RigBus, open_bus
from rig.codec.database import CompiledDatabase, compile_database
from rig.codec.message import CompiledMessage
from rig.dbc import load_dbc
from rig.e2e import ACCEPTED, E2EReceiver, E2EStatus, e2e_spec
from rig.e2e_state import E2EState, E2EStateMachine
from rig.errors import RigError
from rig.monitor.source import (
    TIMEOUT_CYCLES,
    BusCounters,
    CatalogUpdate,
    EndUpdate,
    EventUpdate,
    FramesSeen,
    MessageInfo,
    SignalInfo,
    SignalsUpdate,
    Source,
    SourceError,
    Tick,
    Update,
    Value,
)
from rig.monitor.state import RATE_TIMES_MAX

__all__ = ["BATCH_FRAMES", "FLUSH_NS", "TIMEOUT_CYCLES", "BusSource", "load_catalog"]

#: frames read per bus call at most
BATCH_FRAMES = 1000
#: how often the thread hands the screen its coalesced updates [ns]
FLUSH_NS = 100_000_000
#: unknown ids remembered (for the "unknown ids" line); more are only counted
UNKNOWN_IDS_MAX = 64
#: events of one kind per message shown in full: the first 10, then every 1000th
_EVENT_BURST = 10
#: a frame's own stamp is used when it lies this close to the wall clock [ns], else its read time
_STAMP_SLACK_NS = 10_000_000_000


@dataclass
class _Rx:
    """What the thread keeps of one DBC message between flushes."""

    msg: CompiledMessage
    receiver: E2EReceiver | None
    sm: E2EStateMachine | None
    cycle_ns: int
    count: int = 0
    bad: int = 0
    times: list[int] = field(default_factory=list)
    last_data: bytes | None = None
    last_ns: int = 0
    seen: bool = False
    timed_out: bool = False
    quiet_state: str = ""  # an E2E state change whose event was rate-limited


def load_catalog(paths: Sequence[str]) -> tuple[list[CompiledDatabase], list[str]]:
    """The DBCs at ``paths``, loaded strictly and compiled; raises :class:`SourceError` (one line)
    for one that cannot be used. Also the warnings (an id in two DBCs: the first one's message)."""
    dbs: list[CompiledDatabase] = []
    for path in paths:
        try:
            dbs.append(compile_database(load_dbc(path), name=os.path.basename(path)))
        except RigError as exc:
            raise SourceError(str(exc)) from exc
        except Exception as exc:  # cantools / the codec on a DBC it cannot take
            raise SourceError(f"{path}: {type(exc).__name__}: {' '.join(str(exc).split())}") from exc
    return dbs, []


def message_info(msg: CompiledMessage, protected: bool) -> MessageInfo:
    """The monitor's view of a compiled DBC message."""
    source = msg.cantools_message
    signals = tuple(SignalInfo(s.name, str(s.unit or "")) for s in source.signals)
    return MessageInfo(msg.name, msg.frame_id, msg.is_extended_frame, msg.cycle_time_ms or None, signals,
                       protected)


def _plain(value: object) -> Value:
    if isinstance(value, bool | int | str) or value is None:
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return str(value)  # a cantools NamedSignalValue: its choice name


class BusSource(Source):
    """Frames of one bus decoded with the DBCs (see the module docstring)."""

    def __init__(self, spec: str, dbc_paths: Sequence[str], *, flush_ns: int = FLUSH_NS) -> None:
        super().__init__()
        self.spec = spec
        self.dbc_paths = list(dbc_paths)
        self.description = f"bus {spec}"
        self._flush_ns = flush_ns
        self._bus: RigBus | None = None
        self._by_id: dict[tuple[int, bool], _Rx] = {}
        self._infos: list[MessageInfo] = []
        self._warnings: list[str] = []
        self._frames = 0
        self._unknown = 0
        self._unknown_ids: list[int] = []
        self._bad = 0
        self._decode_errors = 0
        self._error_frames = 0
        self._event_counts: dict[tuple[str, str], int] = {}
        self._pending: list[Update] = []

    # ------------------------------------------------------------------ open / close
    def _open(self) -> None:
        dbs, self._warnings = load_catalog(self.dbc_paths)
        for db in dbs:
            for msg in db.messages:
                key = (msg.frame_id, msg.is_extended_frame)
                if key in self._by_id:
                    other = self._by_id[key].msg.name
                    self._warnings.append(f'{db.name}: message "{msg.name}" has the id 0x{msg.frame_id:X} of '
                                          f'"{other}" of an earlier DBC; "{other}" is shown')
                    continue
                receiver = sm = None
                try:
                    spec = e2e_spec(msg)
                    if spec is not None:
                        receiver = E2EReceiver(msg, spec)
                        sm = E2EStateMachine()
                except RigError as exc:
                    self._warnings.append(f"{db.name}: {exc} (no E2E check of it)")
                cycle_ms = msg.cycle_time_ms or 0
                self._by_id[key] = _Rx(msg, receiver, sm, cycle_ms * 1_000_000)
                self._infos.append(message_info(msg, receiver is not None))
        try:
            self._bus = open_bus(self.spec)
        except RigError as exc:
            raise SourceError(str(exc)) from exc

    def _close(self) -> None:
        if self._bus is not None:
            with contextlib.suppress(RigError):
                self._bus.close()

    # ------------------------------------------------------------------ the thread
    def _run(self) -> None:
        bus = self._bus
        assert bus is not None
        now = time.time_ns()
        self._push([CatalogUpdate(tuple(self._infos))])
        for text in self._warnings:
            self._pending.append(EventUpdate(now, "warning", text))
        next_flush = time.monotonic_ns()
        stopping = self._stopping
        while not stopping.is_set():
            try:
                first = bus.recv(0.05)
                frames = [first] if first is not None else []
                if first is not None:
                    frames.extend(bus.drain(BATCH_FRAMES))
            except RigError as exc:
                self._flush()
                self._push([EndUpdate(f"bus error: {exc}")])
                return
            if frames:
                self.receive(frames, time.time_ns())
            mono = time.monotonic_ns()
            if mono >= next_flush:
                self._flush()
                next_flush = mono + self._flush_ns

    def receive(self, frames: Sequence[can.Message], read_ns: int) -> None:
        """The small per-frame work on frames read at ``read_ns`` (epoch ns)."""
        by_id = self._by_id
        lo, hi = read_ns - _STAMP_SLACK_NS, read_ns + _STAMP_SLACK_NS
        for frame in frames:
            self._frames += 1
            if frame.is_error_frame:
                self._error_frames += 1
                continue
            rx = by_id.get((frame.arbitration_id, bool(frame.is_extended_id)))
            if rx is None:
                self._unknown += 1
                if len(self._unknown_ids) < UNKNOWN_IDS_MAX and frame.arbitration_id not in self._unknown_ids:
                    self._unknown_ids.append(frame.arbitration_id)
                continue
            if frame.is_remote_frame:
                continue
            stamp = frame.timestamp
            t = int(stamp * 1e9) if isinstance(stamp, float) and math.isfinite(stamp) else 0
            if not lo <= t <= hi:
                t = read_ns
            data = bytes(frame.data)
            rx.count += 1
            rx.times.append(t)
            if len(rx.times) > RATE_TIMES_MAX:
                del rx.times[: len(rx.times) - RATE_TIMES_MAX]
            rx.last_ns = t
            rx.seen = True
            if rx.timed_out:
                rx.timed_out = False
                self._pending.append(EventUpdate(t, "timeout_end", f'message "{rx.msg.name}" received again',
                                                 message=rx.msg.name))
            usable = True
            if rx.receiver is not None and rx.sm is not None:
                status = rx.receiver.check(data)
                usable = status in ACCEPTED  # the values of a frame failing its E2E check are not shown
                before = rx.sm.state
                after = rx.sm.check(status)
                if after is not before:
                    self._e2e_event(t, rx, before, after, status)
            if len(data) != rx.msg.length:
                rx.bad += 1
                self._bad += 1
            elif usable:
                rx.last_data = data

    def _e2e_event(self, t: int, rx: _Rx, before: E2EState, after: E2EState, status: E2EStatus) -> None:
        name = rx.msg.name
        n = self._event_counts.get(("e2e_state", name), 0) + 1
        self._event_counts[("e2e_state", name)] = n
        if n <= _EVENT_BURST or n % 1000 == 0:
            more = f" ({n} so far)" if n > _EVENT_BURST else ""
            self._pending.append(EventUpdate(t, "e2e_state", f'message "{name}" E2E {before.name} -> '
                                             f"{after.name} (last status {status.name}){more}",
                                             message=name, state=after.name))
        else:  # the state still reaches the screen, at the next flush, without a line
            rx.quiet_state = after.name

    def _flush(self) -> None:
        """Decode each message's latest frame, check the timeouts, hand everything over."""
        now = time.time_ns()
        out = self._pending
        self._pending = []
        for rx in self._by_id.values():
            if rx.count or rx.bad:
                out.append(FramesSeen(rx.msg.name, rx.count, tuple(rx.times), rx.bad))
                rx.count = rx.bad = 0
                rx.times.clear()
            data = rx.last_data
            if data is not None:
                rx.last_data = None
                try:
                    decoded = rx.msg.decode(data, decode_choices=True)
                except Exception as exc:  # untrusted payloads: any codec error is one count
                    self._decode_errors += 1
                    self._limited(now, "decode_error", rx.msg.name,
                                  f'message "{rx.msg.name}": {type(exc).__name__}: {exc}')
                else:
                    out.append(SignalsUpdate(rx.msg.name, {k: _plain(v) for k, v in decoded.items()}))
            if rx.quiet_state:
                out.append(EventUpdate(now, "e2e_state", "", message=rx.msg.name, state=rx.quiet_state))
                rx.quiet_state = ""
            if rx.seen and rx.cycle_ns and not rx.timed_out and now - rx.last_ns > TIMEOUT_CYCLES * rx.cycle_ns:
                rx.timed_out = True
                out.append(EventUpdate(now, "timeout", f'message "{rx.msg.name}" not received for '
                                       f"{(now - rx.last_ns) / 1e6:.0f} ms ({TIMEOUT_CYCLES} x "
                                       f"{rx.cycle_ns // 1_000_000} ms cycle)", message=rx.msg.name))
        out.append(BusCounters(self._frames, self._unknown, tuple(self._unknown_ids), self._bad,
                               self._decode_errors, self._error_frames))
        out.append(Tick(now))
        self._push(out)

    def _limited(self, t: int, kind: str, key: str, text: str) -> None:
        n = self._event_counts.get((kind, key), 0) + 1
        self._event_counts[(kind, key)] = n
        if n <= _EVENT_BURST or n % 1000 == 0:
            self._pending.append(EventUpdate(t, "error", text + (f" ({n} so far)" if n > _EVENT_BURST else "")))
