"""What a run did: :class:`RunStats` (counters and latency histograms in constant memory).

Lateness (wake-up minus deadline) and execution time (CPU-bound work of a cycle) of every cycle go
into :class:`rig.histogram.LatencyHistogram` s through :meth:`RunStats.record_cycle`: a few hundred
ns a cycle and the same 64 KiB after one minute or one day. The cycles since the last
:meth:`RunStats.window` call are counted in a window pair of histograms; ``window()`` reports them
(``/rig/stats``), folds them into the run's totals and starts a new window, so a cycle is recorded
once, not twice. :attr:`RunStats.lateness` and :attr:`RunStats.execution` are the whole run so far.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from rig.e2e import ACCEPTED
from rig.histogram import LatencyHistogram

__all__ = ["LATE_NS", "RunStats", "percentiles_us"]

#: a cycle that woke more than this after its deadline is counted in ``late_over_500us``
LATE_NS = 500_000


_ACCEPTED = frozenset(status.name for status in ACCEPTED)


def percentiles_us(values: Iterable[int]) -> dict[str, float]:
    """p50 / p99 / p99.9 / max of ns samples, in µs (nearest-rank, exact: the values are sorted)."""
    data = sorted(values)
    if not data:
        return {"p50": 0.0, "p99": 0.0, "p99.9": 0.0, "max": 0.0}
    n = len(data)

    def rank(q: float) -> float:
        return data[min(n - 1, max(0, math.ceil(q * n) - 1))] / 1000.0

    return {"p50": rank(0.50), "p99": rank(0.99), "p99.9": rank(0.999), "max": data[-1] / 1000.0}


@dataclass
class RunStats:
    """What a run did; printed at the end and logged on ``/rig/stats``. Times in ns unless named."""

    cycles: int = 0
    period_ns: int = 0
    clock: str = ""
    overruns: int = 0
    cycles_skipped: int = 0  # overrun: skip -- cycles dropped after stalls (not run)
    overrun_events: int = 0  # stalls that made the loop skip cycles
    late_over_500us: int = 0
    frames_in: int = 0
    frames_in_local: int = 0  # of frames_in: sent by another role of this process (logged once, at TX)
    frames_out: int = 0
    frames_forwarded: int = 0  # by gateway roles
    frames_unknown: int = 0
    frames_ignored: int = 0
    error_frames: int = 0
    decode_errors: int = 0
    frames_bad: int = 0  # not a CAN frame (id, length, flags): counted, logged as an event, dropped
    frames_conflict: int = 0  # from another sender on an id this process sends
    frames_extra: int = 0  # bad frames between a message's cycles (garbage, spoofers): ignored
    range_errors: int = 0  # received values outside their DBC range: the message invalid, values held
    rx_deferred: int = 0  # cycles that left frames queued for the next (the per-cycle RX budget)
    rx_dropped: int = 0  # frames the buses' receive queues dropped before the rig read them (full)
    send_errors: int = 0  # frames the bus refused (TX buffer full, bus off): counted, the run goes on
    frames_replayed: int = 0  # sent by feeds (rig.replay.feed): frames of a log, from inside the loop
    e2e: dict[str, int] = field(default_factory=dict)
    timeouts: int = 0
    sim_time_ns: int = 0
    wall_time_ns: int = 0
    stopped_by: str = "duration"
    error: str = ""  # why it failed, one line (stopped_by "error" / "log error")
    # the cycles up to the last window() (folded) and since (the window): each cycle recorded once
    _late_done: LatencyHistogram = field(default_factory=LatencyHistogram, init=False, repr=False)
    _exec_done: LatencyHistogram = field(default_factory=LatencyHistogram, init=False, repr=False)
    _late_window: LatencyHistogram = field(default_factory=LatencyHistogram, init=False, repr=False)
    _exec_window: LatencyHistogram = field(default_factory=LatencyHistogram, init=False, repr=False)
    _late_over_at_window: int = field(default=0, init=False, repr=False)

    def record_cycle(self, late_ns: int, exec_ns: int) -> None:
        """One cycle's lateness and execution time (ns); counts it in ``late_over_500us`` if late."""
        self._late_window.record(late_ns)
        self._exec_window.record(exec_ns)
        if late_ns > LATE_NS:
            self.late_over_500us += 1

    @property
    def lateness(self) -> LatencyHistogram:
        """Lateness of every cycle recorded so far (a snapshot: recording into it changes nothing)."""
        h = self._late_done.copy()
        h.merge(self._late_window)
        return h

    @property
    def execution(self) -> LatencyHistogram:
        """Execution time of every cycle recorded so far (a snapshot)."""
        h = self._exec_done.copy()
        h.merge(self._exec_window)
        return h

    def window(self) -> dict[str, Any]:
        """The ``/rig/stats`` record of the cycles since the last call (counters: run totals), then a
        new window. ``late_over_500us`` counts the window's cycles late by more than 500 µs."""
        late, exe = self._late_window, self._exec_window
        record = {
            "final": False,
            "cycles": self.cycles,
            "lateness_us": late.percentiles_us(),
            "exec_us": exe.percentiles_us(),
            "overruns": self.overruns,
            "frames_in": self.frames_in,
            "frames_out": self.frames_out,
            "decode_errors": self.decode_errors,
            "timeouts": self.timeouts,
            "e2e_errors": sum(self.e2e_errors().values()),
            "late_over_500us": self.late_over_500us - self._late_over_at_window,
        }
        self._late_over_at_window = self.late_over_500us
        self._late_done.merge(late)
        self._exec_done.merge(exe)
        late.reset()
        exe.reset()
        return record

    def e2e_errors(self) -> dict[str, int]:
        """Received frames per E2E status whose data were not used (CRC, sequence, repeated):
        every status but those of :data:`rig.e2e.ACCEPTED` (OK_SOME_LOST and SYNC frames are used)."""
        return {k: v for k, v in self.e2e.items() if v and k not in _ACCEPTED}

    def summary(self) -> dict[str, Any]:
        rtf = self.sim_time_ns / self.wall_time_ns if self.wall_time_ns else 0.0
        return {
            "clock": self.clock,
            "cycles": self.cycles,
            "period_us": self.period_ns / 1000,
            "sim_time_s": self.sim_time_ns / 1e9,
            "wall_time_s": self.wall_time_ns / 1e9,
            "real_time_factor": rtf,
            "lateness_us": self.lateness.percentiles_us(),
            "exec_us": self.execution.percentiles_us(),
            "overruns": self.overruns,
            "cycles_skipped": self.cycles_skipped,
            "overrun_events": self.overrun_events,
            "late_over_500us_per_10k": (1e4 * self.late_over_500us / self.cycles) if self.cycles else 0.0,
            "frames_in": self.frames_in,
            "frames_in_local": self.frames_in_local,
            "frames_out": self.frames_out,
            "frames_forwarded": self.frames_forwarded,
            "frames_unknown": self.frames_unknown,
            "frames_ignored": self.frames_ignored,
            "error_frames": self.error_frames,
            "decode_errors": self.decode_errors,
            "frames_bad": self.frames_bad,
            "frames_conflict": self.frames_conflict,
            "frames_extra": self.frames_extra,
            "range_errors": self.range_errors,
            "rx_deferred": self.rx_deferred,
            "rx_dropped": self.rx_dropped,
            "send_errors": self.send_errors,
            **({"frames_replayed": self.frames_replayed} if self.frames_replayed else {}),
            # statuses whose frames were not used (OK_SOME_LOST and SYNC frames are: see rig.e2e.ACCEPTED)
            "e2e_errors": self.e2e_errors(),
            "timeouts": self.timeouts,
            "stopped_by": self.stopped_by,
            **({"error": self.error} if self.error else {}),
        }

    def format(self) -> str:
        s = self.summary()
        lat, ex = s["lateness_us"], s["exec_us"]

        def tails(p: dict[str, float]) -> str:
            return f"p50 {p['p50']:8.1f}  p99 {p['p99']:8.1f}  p99.9 {p['p99.9']:8.1f}  max {p['max']:8.1f}"

        skipped = (f" ({s['cycles_skipped']} cycles skipped in {s['overrun_events']} stalls)"
                   if s["cycles_skipped"] else "")
        forwarded = f"  forwarded {s['frames_forwarded']}" if s["frames_forwarded"] else ""
        lines = [
            f"cycles {s['cycles']} at {s['period_us']:g} us ({s['clock']} clock), "
            f"sim {s['sim_time_s']:.3f} s, wall {s['wall_time_s']:.3f} s, "
            f"{s['real_time_factor']:.1f}x real time, stopped by {s['stopped_by']}",
            f"lateness us  {tails(lat)}   >500us per 10k: {s['late_over_500us_per_10k']:.1f}",
            f"exec us      {tails(ex)}   overruns: {s['overruns']}{skipped}",
            f"frames in {s['frames_in']} (from roles of this process {s['frames_in_local']}, "
            f"not used here {s['frames_ignored']}, not in the DBC {s['frames_unknown']})"
            f"  out {s['frames_out']}{forwarded}  error frames {s['error_frames']}  "
            f"decode errors {s['decode_errors']}  E2E errors {s['e2e_errors'] or 0}  "
            f"timeouts {s['timeouts']}",
        ]
        untrusted = {k: s[k] for k in ("frames_bad", "frames_conflict", "frames_extra", "range_errors",
                                       "rx_deferred", "rx_dropped", "send_errors") if s[k]}
        if untrusted:
            lines.append("bad input: " + "  ".join(f"{k.replace('_', ' ')} {v}"
                                                   for k, v in untrusted.items()))
        if self.error:
            lines.append(f"error: {self.error}")
        return "\n".join(lines)
