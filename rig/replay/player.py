"""The timed player: the frames of a :class:`~rig.replay.select.Schedule` onto CAN buses.

Timing
    One absolute schedule from one anchor: ``anchor = perf_counter_ns() + lead_in_ns`` (20 ms, so
    set-up jitter is not the first frame's error) and frame k is due at ``anchor + offset_ns[k]``
    (pass j of an endless loop: ``+ j * duration_ns``). Nothing is accumulated, so the end of a
    10-minute log is as punctual as its start. The next frames are built (rewrite and
    :class:`can.Message` included) *before* waiting for their deadline; after it only the sends
    happen, frames due together back to back (at most :data:`MAX_BURST` a wait). Logging and
    reporting follow the sends, before the next wait. Waiting: :class:`rig.replay.timing.Waiter`
    (``sleep_spin`` | ``spin`` | ``sleep``). Per-frame errors: :class:`~rig.replay.timing.ReplayTiming`.

Targets
    One :class:`~rig.bus.RigBus` takes every frame, or a mapping ``log channel name -> bus`` (a
    rig log's roles, an ASC channel "1"): then every channel of the scheduled frames must be
    mapped and every key must be a channel of the log (one-line ConfigError listing them). The
    player does not own the buses; :class:`OpenedTargets` opens them from ``--bus`` values
    (:func:`parse_targets`).

Failures
    A frame the bus refuses (:class:`~rig.errors.BusError`) is counted in ``frames_failed``, warned
    about (rate-limited: the first 10 per id, then every 1000th, with the count) and logged as a
    ``send_error`` event (same limit); the replay goes on. Error frames go out as they are (a bus
    that cannot send them refuses them); remote frames get their id mapped; E2E and the map
    apply to data frames (:class:`~rig.replay.rewrite.FrameRewriter`).

Stopping
    SIGINT / SIGTERM (handled while :meth:`Player.run` runs in the main thread): the frame being
    sent is finished, the log closed complete; ``stopped_by`` is ``SIGINT`` / ``SIGTERM`` (the CLI
    exits 130 / 143). ``stop(reason)`` does the same from Python. A failing log write (a full disk)
    stops the replay: ``stopped_by`` ``log error``. In step mode ``q`` or the end of the input
    stops it: ``quit`` (an interrupted run, exit 130 in the CLI).

Progress
    :meth:`Player.position` (from any thread, e.g. a progress line's) reads what the loop counts
    anyway (frames sent and failed, the timing recorder): the frames done, the log time of the
    last one, the loop pass. Nothing is added to the per-frame work.

Output log (``log_path``)
    :class:`rig.log.writer.RunLogWriter` (128 KiB chunks: SIGKILL loses at most that): every frame
    sent on ``/can/tx`` at its emission time (Unix epoch ns; ``bus`` = the target's name: the
    mapped log channel, or the single bus's channel; ``message`` = the DBC name of the id sent,
    else the name the source log stored), ``send_error`` events, a ``stop`` event, the final
    ``/rig/stats`` record (``final: true``, :meth:`ReplayTiming.as_dict`, ``stopped_by``), metadata
    ``replay`` (source log, options, targets) and ``replay_stats``, and the given attachments.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType, TracebackType
from typing import IO, Any

import can
import numpy as np

from rig.bus import BusSpec, RigBus, open_bus, parse_bus_spec
from rig.clock import WaitMode
from rig.errors import BusError, ConfigError, LogError
from rig.replay.frames import (
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_ESI,
    FLAG_EXTENDED,
    FLAG_FD,
    FLAG_REMOTE,
    FrameTable,
)
from rig.replay.keys import KeyReader
from rig.replay.rewrite import FrameRewriter
from rig.replay.select import Schedule
from rig.replay.timing import ReplayTiming, TimingRecorder, Waiter

#: the schedule's anchor is this long after the start of :meth:`Player.run` [ns]
LEAD_IN_NS = 20_000_000
#: frames due at one time sent after one wait, at most
MAX_BURST = 64
#: frames prepared from the schedule's arrays at a time
_CHUNK = 4096
#: send errors reported per id in full, then every ``_REPORT_EVERY``-th
_REPORT_FIRST = 10
_REPORT_EVERY = 1000
_STANDARD_ID_MAX = 0x7FF
_LOG_CHUNK = 128 * 1024

Targets = RigBus | Mapping[str, RigBus]


@dataclass(frozen=True)
class TargetSpec:
    """One ``--bus`` value: ``SPEC`` (``channel`` None: every frame) or ``CHANNEL=SPEC``."""

    channel: str | None
    spec: BusSpec


def parse_targets(values: Sequence[str]) -> list[TargetSpec]:
    """``--bus`` values: one ``SPEC``, or any number of ``CHANNEL=SPEC``.

    ``CHANNEL=SPEC`` is told from a spec by the text before the first ``=``: a spec always has
    a space or a ``:`` there (``pcan:X bitrate=500000``), a channel name neither. One-line
    ConfigError for a bad spec, a channel named twice, or a plain spec mixed with mapped ones.
    """
    if not values:
        raise ConfigError("--bus: Expected a bus spec (e.g. local:demo) or CHANNEL=SPEC, but got none.")
    out: list[TargetSpec] = []
    seen: set[str] = set()
    for value in values:
        head, eq, rest = value.partition("=")
        channel: str | None = None
        text = value
        if eq and head and not any(c.isspace() or c == ":" for c in head):
            channel, text = head, rest
        try:
            spec = parse_bus_spec(text)
        except BusError as exc:
            raise ConfigError(f"--bus {value}: {exc}") from None
        if channel is not None:
            if channel in seen:
                raise ConfigError(f'--bus: Expected each channel mapped once, but got "{channel}" twice.')
            seen.add(channel)
        out.append(TargetSpec(channel, spec))
    plain = [t for t in out if t.channel is None]
    if plain and len(out) > 1:
        raise ConfigError(
            f'--bus: Expected one SPEC, or CHANNEL=SPEC for each channel, but got "{plain[0].spec}" '
            "together with other --bus values."
        )
    return out


class OpenedTargets:
    """The buses of :func:`parse_targets` values, opened (a context manager; ``close()`` safe
    twice). ``targets`` is what :class:`Player` takes."""

    def __init__(self, specs: Sequence[TargetSpec]) -> None:
        self._buses: list[RigBus] = []
        self.targets: Targets
        try:
            mapping: dict[str, RigBus] = {}
            for t in specs:
                bus = open_bus(t.spec)
                self._buses.append(bus)
                if t.channel is None:
                    self.targets = bus
                else:
                    mapping[t.channel] = bus
            if mapping:
                self.targets = mapping
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        buses, self._buses = self._buses, []
        for bus in buses:
            bus.close()

    def __enter__(self) -> OpenedTargets:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()


def _bus_name(bus: RigBus) -> str:
    channel = bus.spec.channel
    return bus.spec.interface if channel is None else str(channel)


def format_frame(k: int, log_s: float, channel: str, msg: can.Message, name: str) -> str:
    """One frame candump-style, with its index and log time: ``#12 (0.010000) DECU 101#A1B2  Name``."""
    ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    if msg.is_remote_frame:
        body = f"{ident}#R{msg.dlc if msg.dlc else ''}"
    elif msg.is_fd:
        flags = (1 if msg.bitrate_switch else 0) | (2 if msg.error_state_indicator else 0)
        body = f"{ident}##{flags:X}{bytes(msg.data).hex().upper()}"
    else:
        body = f"{ident}#{bytes(msg.data).hex().upper()}"
    if msg.is_error_frame:
        body += "  (error frame)"
    return f"#{k} ({log_s:.6f}) {channel} {body}" + (f"  {name}" if name else "")


@dataclass(frozen=True)
class ReplayPosition:
    """How far a replay is (:meth:`Player.position`): ``frames_done`` sent or refused of
    ``frames_total`` (None: endless), the log time of the last frame done [ns from the log's
    start] of ``log_end_ns`` (the last scheduled frame's), and its loop ``pass_index`` (0-based)
    of ``passes`` (0: forever)."""

    frames_done: int
    frames_total: int | None
    log_ns: int
    log_end_ns: int
    pass_index: int
    passes: int


@dataclass
class _Chunk:
    """Consecutive frames of the schedule as plain ints (numpy scalars cost ~100 ns each)."""

    k: int
    rows: list[int]
    offsets: list[int]
    iterations: list[int]
    ids: list[int]
    flags: list[int]
    dlc: list[int]
    channel: list[int]
    message: list[int]
    begin: list[int]
    end: list[int]


@dataclass
class _Out:
    """A frame built ahead of its deadline."""

    k: int
    row: int
    msg: can.Message
    bus: RigBus
    target: str
    name: str
    deadline_ns: int = 0
    emitted_ns: int = 0
    error: str | None = None


class Player:
    """Sends a schedule's frames at their due times (see the module docstring).

    ``Player(table, schedule, targets, rewriter=..., log_path=..., wait=...)`` is a context
    manager; :meth:`run` returns the :class:`ReplayTiming`. ``step``: one frame per keypress
    (``keys``: a :class:`KeyReader`, default one on stdin; frames printed to ``out``).
    ``warn`` gets each one-line warning (default: stderr, ``rig replay: warning: ...``).
    """

    def __init__(
        self,
        table: FrameTable,
        schedule: Schedule,
        targets: Targets,
        *,
        rewriter: FrameRewriter | None = None,
        log_path: str | Path | None = None,
        wait: WaitMode = "sleep_spin",
        step: bool = False,
        keys: KeyReader | None = None,
        out: IO[str] | None = None,
        warn: Callable[[str], None] | None = None,
        metadata: Mapping[str, str] | None = None,
        attachments: Mapping[str, bytes] | None = None,
        lead_in_ns: int = LEAD_IN_NS,
        handle_signals: bool = True,
    ) -> None:
        self.table = table
        self.schedule = schedule
        self.rewriter = rewriter
        self.log_path = None if log_path is None else Path(log_path)
        self.waiter = Waiter(wait)
        self.step = step
        self._keys = keys
        self._out = out
        self.warn: Callable[[str], None] = warn if warn is not None else _stderr_warning
        """Gets each one-line warning (may be replaced before :meth:`run`)."""
        self._metadata = dict(metadata or {})
        self._attachments = dict(attachments or {})
        if lead_in_ns < 0:
            raise ConfigError(f"Player: Expected lead_in_ns greater than or equal to 0, but got {lead_in_ns}.")
        self.lead_in_ns = lead_in_ns
        self.handle_signals = handle_signals
        self._stop: str | None = None
        self._writer: Any = None
        self._closed = False
        self._ran = False
        self._send_errors: dict[int, int] = {}
        self.timing = ReplayTiming(wait=wait, step=step)
        self.recorder: TimingRecorder | None = None
        """The run's per-frame errors (set when :meth:`run` starts; read them from another thread
        with :meth:`TimingRecorder.errors_since`)."""
        rows = schedule.index
        self._log_end_ns = int(table.t_ns[rows].max()) - table.start_ns if len(rows) else 0
        self._bind_targets(targets)
        self._check_ids()

    # ------------------------------------------------------------------ set-up
    def _bind_targets(self, targets: Targets) -> None:
        table = self.table
        used = np.unique(table.channel[self.schedule.index]) if len(self.schedule) else np.zeros(0, np.uint16)
        used_names = [table.channels[int(i)] for i in used]
        self._buses: list[RigBus] = []
        self._names: list[str] = []
        self._channel_target = [-1] * len(table.channels)
        if isinstance(targets, RigBus):
            self._buses.append(targets)
            self._names.append(_bus_name(targets))
            self._channel_target = [0] * len(table.channels)
            self._target_text = str(targets.spec)
            return
        shown = ", ".join(f'"{c}"' for c in table.channels) or "none"
        for name, bus in targets.items():
            if name not in table.channels:
                raise ConfigError(
                    f'--bus {name}=...: {table.source or "the log"} has no channel "{name}"; '
                    f"its channels: {shown}."
                )
            self._channel_target[table.channels.index(name)] = len(self._buses)
            self._buses.append(bus)
            self._names.append(name)
        missing = [n for n in used_names if n not in targets]
        if missing:
            listed = ", ".join(f'"{n}"' for n in missing)
            raise ConfigError(
                f"--bus: frames of channel(s) {listed} have no --bus CHANNEL=SPEC "
                f"(the log's channels: {shown}); map them or leave them out with --role."
            )
        self._target_text = ", ".join(f"{n}={b.spec}" for n, b in targets.items())

    def _check_ids(self) -> None:
        """A standard frame must not be mapped to an id beyond 11 bits."""
        rw = self.rewriter
        if rw is None or not rw.id_map or not len(self.schedule):
            return
        rows = self.schedule.index
        standard = (self.table.flags[rows] & (FLAG_EXTENDED | FLAG_ERROR)) == 0
        for ident in np.unique(self.table.arbitration_id[rows][standard]).tolist():
            new = rw.map_id(int(ident))
            if new > _STANDARD_ID_MAX:
                raise ConfigError(
                    f"--map 0x{ident:X}=0x{new:X}: Expected a standard (11-bit) id for the standard "
                    f"frames of 0x{ident:X}, less than or equal to 0x{_STANDARD_ID_MAX:X}, but got 0x{new:X}."
                )

    def position(self) -> ReplayPosition:
        """Where the replay is now (see :class:`ReplayPosition`); safe from another thread while
        :meth:`run` runs (it reads two counters and the schedule's arrays)."""
        t = self.timing
        done = t.frames_sent + t.frames_failed
        s = self.schedule
        total = None if s.repeat else len(s)
        log_ns = 0
        pass_index = 0
        if done > 0 and len(s):
            k = done - 1 if total is None else min(done, total) - 1
            row, _offset, pass_index = s.frame(k)
            log_ns = int(self.table.t_ns[row]) - self.table.start_ns
        return ReplayPosition(done, total, log_ns, self._log_end_ns, pass_index, s.loops)

    # ------------------------------------------------------------------ lifecycle
    def stop(self, reason: str = "stop") -> None:
        """Stop after the frame being sent (from a signal handler or another thread)."""
        if self._stop is None:
            self._stop = reason

    def _stopped(self) -> bool:
        return self._stop is not None

    def close(self) -> None:
        """Close the output log (safe twice; :meth:`run` closes it already)."""
        if self._closed:
            return
        self._closed = True
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()

    def __enter__(self) -> Player:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()

    # ------------------------------------------------------------------ run
    def run(self) -> ReplayTiming:
        """Send the schedule; returns the timing report (``stopped_by`` says why it ended)."""
        if self._ran or self._closed:
            raise ConfigError("Player.run: a player runs once; make a new one.")
        self._ran = True
        self._open_log()
        old: dict[int, Any] = {}
        if self.handle_signals and threading.current_thread() is threading.main_thread():

            def on_signal(signum: int, frame: FrameType | None) -> None:
                self.stop(signal.Signals(signum).name)

            old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
        recorder = TimingRecorder(None if self.schedule.repeat else len(self.schedule))
        self.recorder = recorder
        try:
            self._loop(recorder)
        except LogError as exc:
            self._stop = "log error"
            self.warn(str(exc))
        except BaseException:
            self._stop = "error"
            raise
        finally:
            for sig, handler in old.items():
                signal.signal(sig, handler)
            timing = self.timing
            timing.stopped_by = self._stop or "end"
            if self.rewriter is not None:
                timing.unprotectable = self.rewriter.unprotectable
            if not self.step:
                recorder.fill(timing)
            self._finish_log()
        return self.timing

    def _open_log(self) -> None:
        if self.log_path is None:
            return
        from rig.log.writer import RunLogWriter

        self._writer = RunLogWriter(self.log_path, chunk_size=_LOG_CHUNK)
        schedule = self.schedule
        meta = {
            "source": self.table.source,
            "frames_in_log": str(len(self.table)),
            "frames_per_pass": str(schedule.pass_frames),
            "loops": str(schedule.loops),
            "targets": self._target_text,
            "wait": self.waiter.mode,
            "step": "true" if self.step else "false",
            "e2e": self.rewriter.e2e if self.rewriter is not None else "keep",
            **self._metadata,
        }
        self._writer.add_metadata("replay", meta)
        for name, data in self._attachments.items():
            self._writer.add_attachment(name, data)

    def _finish_log(self) -> None:
        writer = self._writer
        if writer is None or writer.error is not None:
            self.close()
            return
        try:
            now = time.time_ns()
            summary = self.timing.as_dict()
            writer.event(now, "stop", f"replay stopped by {self.timing.stopped_by}",
                         stopped_by=self.timing.stopped_by)
            writer.stats(now, {"final": True, **summary})
            writer.add_metadata("replay_stats", {k: json.dumps(v) for k, v in summary.items()})
        except LogError as exc:
            self.timing.stopped_by = "log error"
            self.warn(str(exc))
        finally:
            self.close()

    def _frames(self) -> Iterator[_Chunk]:
        """The schedule in chunks of plain-int lists, in send order (endless when ``repeat``)."""
        s = self.schedule
        table = self.table
        n = len(s)
        if n == 0:
            return
        k = 0
        shift = 0
        while True:
            for start in range(0, n, _CHUNK):
                stop = min(start + _CHUNK, n)
                rows = s.index[start:stop]
                offsets = s.offset_ns[start:stop]
                its = s.iteration[start:stop]
                if shift:
                    offsets = offsets + np.int64(shift * s.duration_ns)
                    its = its + np.int32(shift)
                yield _Chunk(
                    k=k, rows=rows.tolist(), offsets=offsets.tolist(), iterations=its.tolist(),
                    ids=table.arbitration_id[rows].tolist(), flags=table.flags[rows].tolist(),
                    dlc=table.dlc[rows].tolist(), channel=table.channel[rows].tolist(),
                    message=table.message[rows].tolist(), begin=table.offsets[rows].tolist(),
                    end=table.offsets[rows + 1].tolist(),
                )
                k += stop - start
            if not s.repeat:
                return
            shift += 1

    def _build(self, c: _Chunk, i: int) -> _Out:
        """Frame ``i`` of chunk ``c``: rewritten and made a :class:`can.Message`."""
        table = self.table
        f = c.flags[i]
        ident = c.ids[i]
        ext = bool(f & FLAG_EXTENDED)
        data = table.data[c.begin[i] : c.end[i]]
        stored = table.messages[c.message[i]]
        rw = self.rewriter
        name = stored
        if rw is not None and not f & FLAG_ERROR:
            if f & FLAG_REMOTE:
                new_id = rw.map_id(ident)
            else:
                out = rw.rewrite(ident, ext, data, c.iterations[i])
                new_id, data = out.arbitration_id, out.data
            name = rw.message_name(new_id, ext) or (stored if new_id == ident else "")
            ident = new_id
        msg = can.Message(
            arbitration_id=ident, is_extended_id=ext, is_remote_frame=bool(f & FLAG_REMOTE),
            is_error_frame=bool(f & FLAG_ERROR), is_fd=bool(f & FLAG_FD),
            bitrate_switch=bool(f & FLAG_BRS), error_state_indicator=bool(f & FLAG_ESI),
            dlc=c.dlc[i], data=data, check=False,
        )
        target = self._channel_target[c.channel[i]]
        return _Out(c.k + i, c.rows[i], msg, self._buses[target], self._names[target], name)

    def _loop(self, recorder: TimingRecorder) -> None:
        perf = time.perf_counter_ns
        timing = self.timing
        stopped = self._stopped
        wait_until = self.waiter.wait_until
        step = self.step
        keys = self._keys
        own_keys = False
        if step and keys is None:
            keys = KeyReader()
            own_keys = True
        out = self._out if self._out is not None else sys.stdout
        epoch_offset = time.time_ns() - perf()
        anchor = perf() + self.lead_in_ns
        t_ns = self.table.t_ns
        log_zero = self.table.start_ns
        try:
            for chunk in self._frames():
                offsets = chunk.offsets
                n = len(offsets)
                i = 0
                while i < n:
                    if stopped():
                        return
                    burst = [self._build(chunk, i)]
                    due = offsets[i]
                    i += 1
                    if not step:
                        while i < n and offsets[i] == due and len(burst) < MAX_BURST:
                            burst.append(self._build(chunk, i))
                            i += 1
                    deadline = anchor + due
                    if step:
                        o = burst[0]
                        out.write(format_frame(o.k, (int(t_ns[o.row]) - log_zero) / 1e9, o.target, o.msg, o.name) + "\n")
                        out.flush()
                        assert keys is not None
                        key = keys.read(stopped)
                        if key is None:
                            return
                        if key in ("", "q", "Q"):
                            self.stop("quit")
                            return
                        deadline = perf()
                    elif not wait_until(deadline, stopped):
                        return
                    sent = 0
                    for o in burst:
                        o.deadline_ns = deadline
                        t = perf()
                        o.emitted_ns = t
                        try:
                            o.bus.send(o.msg)
                        except BusError as exc:
                            o.error = str(exc)
                        else:
                            if not step:
                                recorder.add(t - deadline)
                        sent += 1
                        if stopped():
                            break
                    self._after(burst[:sent], epoch_offset)
                    timing.duration_s = (burst[sent - 1].emitted_ns - anchor) / 1e9
        finally:
            if own_keys and keys is not None:
                keys.close()

    def _after(self, burst: Sequence[_Out], epoch_offset: int) -> None:
        """Count, log and report what was just sent (after the sends, before the next wait)."""
        timing = self.timing
        writer = self._writer
        for o in burst:
            msg = o.msg
            log_ns = o.emitted_ns + epoch_offset
            if o.error is not None:
                timing.frames_failed += 1
                count = self._send_errors.get(msg.arbitration_id, 0) + 1
                self._send_errors[msg.arbitration_id] = count
                if count <= _REPORT_FIRST or count % _REPORT_EVERY == 0:
                    more = f" ({count} send errors on this id)" if count > 1 else ""
                    self.warn(f"{o.error} (frame {o.k}, log row {o.row}){more}")
                    if writer is not None:
                        writer.event(log_ns, "send_error", o.error, id=msg.arbitration_id,
                                     bus=o.target, count=count)
                continue
            timing.frames_sent += 1
            if writer is not None:
                writer.frame(
                    log_ns, "tx", msg.arbitration_id, bytes(msg.data), is_extended=msg.is_extended_id,
                    is_fd=msg.is_fd, is_error=msg.is_error_frame, is_remote=msg.is_remote_frame,
                    bitrate_switch=msg.bitrate_switch, error_state_indicator=msg.error_state_indicator,
                    dlc=msg.dlc if msg.is_remote_frame else None, channel=o.target, message=o.name,
                )


def _stderr_warning(text: str) -> None:
    print(f"rig replay: warning: {text}", file=sys.stderr, flush=True)


__all__ = [
    "LEAD_IN_NS",
    "MAX_BURST",
    "OpenedTargets",
    "Player",
    "ReplayPosition",
    "TargetSpec",
    "Targets",
    "format_frame",
    "parse_targets",
]
