"""One-line progress displays on a terminal for long commands (``rig run``, ``rig test``,
``rig log export``, ``rig replay``).

The line is drawn by a thread of its own (:class:`ProgressLine`), never by the rig's loop: the loop
only hands the latest ``/rig/stats`` window to a sink by reference (:class:`RunProgress`), so a
terminal that blocks (a slow ssh link, Ctrl-S) stalls the drawing thread, not the run. Shown only
where the stream is a terminal and ``-q`` is not given. The other commands' work hands its position
over the same way: :class:`ExportProgress` reads a :class:`rig.log.export.ExportPosition` the
exporter stores into, :class:`ReplayProgress` the counters a :class:`rig.replay.player.Player`
keeps anyway.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, Final, TextIO

from rig.sinks import RunInfo, Sink

if TYPE_CHECKING:
    from rig.log.export import ExportPosition
    from rig.replay.player import Player

CLEAR: Final = "\r\033[K"
"""Carriage return and erase to the end of the line: what every redraw starts with."""


class ProgressLine:
    """Redraws ``render()`` on ``stream`` every ``period_s`` [s] from its own thread (``None``: nothing
    to show now). :meth:`clear` removes the line (before a command prints lines of its own);
    :meth:`close` stops the thread and clears; safe twice."""

    def __init__(self, stream: TextIO, render: Callable[[], str | None], *, period_s: float = 0.2,
                 name: str = "rig-progress") -> None:
        self.stream = stream
        self.render = render
        self.period_s = period_s
        self.lock = threading.Lock()  # held while drawing: callers changing what render() reads may take it
        self._shown = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._tick, name=name, daemon=True)
        self._thread.start()

    def _tick(self) -> None:
        while not self._stop.wait(self.period_s):
            with self.lock:
                line = self.render()
                if line is None:
                    continue
                self.stream.write(CLEAR + line)
                self.stream.flush()
                self._shown = True

    def clear(self) -> None:
        with self.lock:
            if self._shown:
                self.stream.write(CLEAR)
                self.stream.flush()
                self._shown = False

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join()
        self.clear()

    def __enter__(self) -> ProgressLine:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RunProgress(Sink):
    """``rig run``'s line: elapsed / duration of schedule time, real-time factor, lateness p99 (the
    last stats window, and the worst window so far), E2E errors and RX timeouts, e.g.
    ``rig run: 12.0 / 60.0 s  1.00x real time  late p99 21 us (worst 48 us)  E2E errors 0  timeouts 0``
    (no lateness in virtual time). ``label``: the command it is for (``rig replay against``).
    Fed by the loop's ``/rig/stats`` windows (every ``log.stats_every_ms``)."""

    def __init__(self, duration_s: float | None, *, label: str = "rig run") -> None:
        self.duration_s = duration_s
        self.label = label
        self.period_ns = 0
        self.window: Mapping[str, Any] | None = None
        self.window_wall_s = 0.0  # monotonic time the window arrived [s]
        self.worst_p99_us = 0.0
        self.started = time.monotonic()
        self.virtual = False  # virtual time: no lateness to show

    def start(self, info: RunInfo) -> None:
        self.period_ns = info.period_ns
        self.virtual = info.clock == "virtual"
        self.started = time.monotonic()

    def stats(self, log_ns: int, stats: Mapping[str, Any]) -> None:
        if stats.get("final"):
            return
        p99 = float(stats["lateness_us"]["p99"])
        if p99 > self.worst_p99_us:
            self.worst_p99_us = p99
        self.window_wall_s = time.monotonic()
        self.window = stats  # the loop's only work here: a clock read and one reference

    def render(self) -> str | None:
        w = self.window
        if w is None:
            return None
        sim_s = int(w["cycles"]) * self.period_ns / 1e9  # schedule time at the window
        wall_s = self.window_wall_s - self.started  # wall time at the window
        total = f" / {self.duration_s:.1f}" if self.duration_s is not None and math.isfinite(self.duration_s) else ""
        rtf = f"{sim_s / wall_s:.2f}x real time" if wall_s > 0 else "-"
        late = "" if self.virtual else \
            f"  late p99 {_us(float(w['lateness_us']['p99']))} (worst {_us(self.worst_p99_us)})"
        return (f"{self.label}: {sim_s:.1f}{total} s  {rtf}{late}  E2E errors {w.get('e2e_errors', 0)}  "
                f"timeouts {w['timeouts']}")


class ExportProgress:
    """``rig log export``'s line: records read (of ``total`` when known), log time read of the
    log's span and the share of it, e.g.
    ``rig log export: 412,000 / 1,374,000 messages  12.0 / 60.0 s of log  (20 %)``.
    ``what`` names the records (``frames``, ``messages``); ``start_ns``/``end_ns`` the log's time
    span [ns since the Unix epoch] (None: unknown, then only records and log time since the first)."""

    def __init__(self, position: ExportPosition, what: str, *, total: int | None = None,
                 start_ns: int | None = None, end_ns: int | None = None) -> None:
        self.position = position
        self.what = what
        self.total = total
        self.start_ns = start_ns
        self.end_ns = end_ns
        self.first_ns: int | None = start_ns

    def render(self) -> str | None:
        p = self.position
        records, log_ns = p.records, p.log_time_ns  # two reads of what the exporter stores
        if records <= 0:
            return None
        if self.first_ns is None:
            self.first_ns = log_ns  # no span known: times from the first record seen
        count = f"{records:,}" + (f" / {self.total:,}" if self.total is not None else "")
        at_s = max(0, log_ns - self.first_ns) / 1e9
        if self.start_ns is None or self.end_ns is None:
            return f"rig log export: {count} {self.what}  {at_s:.1f} s of log"
        span_s = (self.end_ns - self.start_ns) / 1e9
        share = min(100.0, 100 * at_s / span_s) if span_s > 0 else 100.0
        return f"rig log export: {count} {self.what}  {min(at_s, span_s):.1f} / {span_s:.1f} s of log  ({share:.0f} %)"


class ReplayProgress:
    """``rig replay``'s line: frames done of the schedule, log time of the last one of the last
    scheduled frame's, the loop pass (with ``--loop``) and the timing error p99 of every frame so
    far, e.g. ``rig replay: 12,345 / 100,000 frames  6.2 / 50.0 s  late p99 35 us``. Reads
    :meth:`rig.replay.player.Player.position` and the errors recorded since the last redraw
    (:class:`rig.replay.timing.ErrorTally`: O(new frames), numpy): the player's loop does no more
    per frame than without the line."""

    def __init__(self, player: Player) -> None:
        from rig.replay.timing import ErrorTally

        self.player = player
        self.tally = ErrorTally()
        self.seen = 0

    def render(self) -> str | None:
        pos = self.player.position()
        if pos.frames_done <= 0:
            return None
        recorder = self.player.recorder
        if recorder is not None:
            errors, self.seen = recorder.errors_since(self.seen)
            self.tally.add(errors)
        frames = f"{pos.frames_done:,}" + (f" / {pos.frames_total:,}" if pos.frames_total is not None else "")
        passes = "" if pos.passes == 1 else \
            f"  pass {pos.pass_index + 1}" + (f"/{pos.passes}" if pos.passes else "")
        late = f"  late p99 {_us(self.tally.percentile_us(0.99))}" if self.tally.count else ""
        return (f"rig replay: {frames} frames{passes}  {pos.log_ns / 1e9:.1f} / {pos.log_end_ns / 1e9:.1f} s"
                f"{late}")


def _us(value: float) -> str:
    """A lateness [us] as the line shows it: one decimal below 10 us."""
    return f"{value:.1f} us" if value < 10 else f"{value:.0f} us"
