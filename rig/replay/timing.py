"""Timing of a replay: waiting for absolute deadlines (:class:`Waiter`) and how well the frames
met them (:class:`TimingRecorder` -> :class:`ReplayTiming`).

A frame's *error* is its emission time minus its deadline [ns], where emission is
``time.perf_counter_ns()`` read right before the bus's ``send`` call and the deadline is the
schedule's anchor plus the frame's offset. Errors are kept in one preallocated int64 array, O(1)
per frame: for a finite replay the array holds every frame; an endless one (``--loop 0``) or one
longer than :data:`MAX_TIMED_FRAMES` keeps the last :data:`MAX_TIMED_FRAMES` errors (a ring),
plus the first 100 for the drift. Percentiles are nearest-rank over the kept errors; *drift* is
the median error of the last 100 frames minus that of the first 100 (0 with fewer than 200
frames): a schedule computed by accumulating gaps would show it growing with the run.

While a replay runs, another thread (a progress line) may read the errors recorded since it last
looked (:meth:`TimingRecorder.errors_since`: nothing is added to the player's per-frame work) and
count them into an :class:`ErrorTally`, whose percentiles cover every error so far within 0.4 %.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from rig.clock import WAIT_MODES, WaitMode
from rig.errors import ConfigError

#: errors kept for the percentiles (8 bytes each: 64 MiB)
MAX_TIMED_FRAMES = 8 * 1024 * 1024
#: frames at each end of the run whose median errors give the drift
DRIFT_FRAMES = 100
#: the longest single sleep [ns]: a stop request (Ctrl-C) is seen within it
SLEEP_SLICE_NS = 50_000_000
#: sleep_spin: sleep until this long before the deadline, then spin [ns] (as rig.clock.WallClock)
SPIN_MARGIN_NS = 300_000


@dataclass
class ReplayTiming:
    """What a replay did and how well it kept time (errors in µs, durations in s)."""

    frames_sent: int = 0
    frames_failed: int = 0
    """Frames the bus refused (counted; the replay went on)."""
    frames_timed: int = 0
    """Frames whose errors the percentiles cover."""
    p50_us: float = 0.0
    p99_us: float = 0.0
    max_us: float = 0.0
    drift_us: float = 0.0
    """Median error of the last 100 frames minus that of the first 100 [µs]."""
    duration_s: float = 0.0
    """From the schedule's anchor to the last frame's emission [s]."""
    stopped_by: str = "end"
    """``end``, ``SIGINT``, ``SIGTERM``, ``quit`` (step mode), ``error`` or ``log error``."""
    wait: str = "sleep_spin"
    step: bool = False
    """Step mode: frames went out on keypresses, nothing was timed."""
    unprotectable: int = 0
    """Frames too short for their message's E2E layout, sent unchanged."""

    def as_dict(self) -> dict[str, Any]:
        """The report as a JSON-able mapping (the log's final ``/rig/stats`` record)."""
        return {
            "frames_sent": self.frames_sent,
            "frames_failed": self.frames_failed,
            "frames_timed": self.frames_timed,
            "error_us": {"p50": self.p50_us, "p99": self.p99_us, "max": self.max_us},
            "drift_us": self.drift_us,
            "duration_s": self.duration_s,
            "stopped_by": self.stopped_by,
            "wait": self.wait,
            "step": self.step,
            "unprotectable": self.unprotectable,
        }

    def format(self) -> str:
        """A short table for the terminal."""
        lines = [
            f"replay: {self.frames_sent} frames sent, {self.frames_failed} failed, "
            f"{self.duration_s:.3f} s, stopped by {self.stopped_by}",
        ]
        if self.step:
            lines.append("  step mode: frames sent on keypresses, timing not measured")
        elif self.frames_timed:
            lines += [
                f"  timing error [us] ({self.wait}, {self.frames_timed} frames)",
                "       p50       p99       max   end drift",
                f"  {self.p50_us:8.1f}  {self.p99_us:8.1f}  {self.max_us:8.1f}  {self.drift_us:10.1f}",
            ]
        if self.unprotectable:
            lines.append(f"  {self.unprotectable} frames too short for their E2E layout, sent unchanged")
        return "\n".join(lines)


class TimingRecorder:
    """Per-frame errors in a preallocated int64 array (see the module docstring)."""

    def __init__(self, expected_frames: int | None) -> None:
        """``expected_frames``: frames the replay will send (None: endless)."""
        cap = MAX_TIMED_FRAMES if expected_frames is None else min(max(expected_frames, 1), MAX_TIMED_FRAMES)
        self._errors: npt.NDArray[np.int64] = np.zeros(cap, dtype=np.int64)
        self._first: npt.NDArray[np.int64] = np.zeros(DRIFT_FRAMES, dtype=np.int64)
        self._cap = cap
        self._pos = 0
        self.count = 0
        self.max_ns = 0

    def add(self, error_ns: int) -> None:
        """One frame's error [ns]."""
        count = self.count
        if count < DRIFT_FRAMES:
            self._first[count] = error_ns
        self._errors[self._pos] = error_ns
        self._pos += 1
        if self._pos == self._cap:
            self._pos = 0
        self.count = count + 1
        if error_ns > self.max_ns or count == 0:
            self.max_ns = error_ns

    def errors_since(self, seen: int) -> tuple[npt.NDArray[np.int64], int]:
        """(the errors recorded after the first ``seen`` [ns], the count now), for a reader in
        another thread while frames are being added: ``count`` is raised only after its error is
        stored. At most the last ``capacity`` errors (a reader more than a ring behind loses the
        oldest); a copy."""
        count = self.count
        cap = self._cap
        new = min(count - seen, cap)
        if new <= 0:
            return np.zeros(0, dtype=np.int64), count
        start = (count - new) % cap
        end = start + new
        if end <= cap:
            return self._errors[start:end].copy(), count
        return np.concatenate((self._errors[start:], self._errors[: end - cap])), count

    def kept(self) -> npt.NDArray[np.int64]:
        """The errors kept, oldest first."""
        if self.count <= self._cap:
            return self._errors[: self.count]
        return np.concatenate((self._errors[self._pos :], self._errors[: self._pos]))

    def fill(self, timing: ReplayTiming) -> ReplayTiming:
        """Put the percentiles, maximum and drift into ``timing``."""
        kept = self.kept()
        n = len(kept)
        timing.frames_timed = n
        if not n:
            return timing
        ordered = np.sort(kept)

        def rank(q: float) -> float:
            return float(ordered[min(n - 1, max(0, math.ceil(q * n) - 1))]) / 1000.0

        timing.p50_us = rank(0.50)
        timing.p99_us = rank(0.99)
        timing.max_us = self.max_ns / 1000.0
        if self.count >= 2 * DRIFT_FRAMES:
            last = kept[-DRIFT_FRAMES:]
            timing.drift_us = (float(np.median(last)) - float(np.median(self._first))) / 1000.0
        return timing


#: ErrorTally: values below this are counted exactly [ns]; above, 128 buckets per power of two
_EXACT_NS = 256
_SUB_BITS = 7
#: ErrorTally: the largest value told apart [ns] (~18 min); larger ones fall in the last bucket
_TALLY_MAX_NS = (1 << 40) - 1


class ErrorTally:
    """Counts of timing errors [ns] in fixed log-linear buckets (exact below 256 ns, then 128 per
    power of two: within 0.4 %), added a numpy array at a time: a progress line's p99 of every
    frame so far at O(new frames) per redraw. Negative errors (early frames) count as 0."""

    def __init__(self) -> None:
        top = _TALLY_MAX_NS.bit_length() - _SUB_BITS  # shifts 1 .. top
        self._counts: npt.NDArray[np.int64] = np.zeros(_EXACT_NS + top * (1 << _SUB_BITS), dtype=np.int64)
        self.count = 0

    @staticmethod
    def _buckets(values_ns: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
        v = np.clip(values_ns, 0, _TALLY_MAX_NS)
        _mantissa, exp = np.frexp(v.astype(np.float64))  # v = m * 2**exp, 0.5 <= m < 1: exact below 2**53
        shift = np.maximum(exp.astype(np.int64) - (_SUB_BITS + 1), 0)
        sub = (v >> shift) - (1 << _SUB_BITS)  # 0..127 where shift > 0
        out: npt.NDArray[np.int64] = np.where(shift > 0, _EXACT_NS + (shift - 1) * (1 << _SUB_BITS) + sub, v)
        return out

    def add(self, values_ns: npt.NDArray[np.int64]) -> None:
        """Count these errors [ns]."""
        if len(values_ns):
            self._counts += np.bincount(self._buckets(values_ns), minlength=len(self._counts))
            self.count += len(values_ns)

    def percentile_us(self, q: float) -> float:
        """Nearest-rank ``q`` quantile (0 <= q <= 1) [µs]: the middle of its bucket; 0.0 while empty."""
        if not self.count:
            return 0.0
        rank = min(self.count, max(1, math.ceil(q * self.count)))
        i = int(np.searchsorted(np.cumsum(self._counts), rank))
        if i < _EXACT_NS:
            return i / 1000.0
        shift, sub = divmod(i - _EXACT_NS, 1 << _SUB_BITS)
        low = ((1 << _SUB_BITS) + sub) << (shift + 1)
        return (low + ((1 << (shift + 1)) - 1) / 2) / 1000.0


class Waiter:
    """Waits for absolute ``perf_counter_ns`` deadlines like :class:`rig.clock.WallClock`
    (``sleep_spin``: sleep to :data:`SPIN_MARGIN_NS` before, then spin; ``spin``; ``sleep``),
    in sleeps of at most :data:`SLEEP_SLICE_NS` so a stop request ends the wait early."""

    def __init__(self, mode: WaitMode = "sleep_spin", spin_margin_ns: int = SPIN_MARGIN_NS) -> None:
        if mode not in WAIT_MODES:
            raise ConfigError(f'--wait: Expected one of {", ".join(WAIT_MODES)}, but got "{mode}".')
        self.mode: WaitMode = mode
        self.spin_margin_ns = spin_margin_ns if mode == "sleep_spin" else 0

    def wait_until(self, deadline_ns: int, stopped: Callable[[], bool]) -> bool:
        """Block until ``deadline_ns``; False when ``stopped()`` turned true first."""
        perf = time.perf_counter_ns
        sleep = time.sleep
        if self.mode != "spin":
            margin = self.spin_margin_ns
            while True:
                remaining = deadline_ns - perf() - margin
                if remaining <= 0:
                    break
                if stopped():
                    return False
                sleep(min(remaining, SLEEP_SLICE_NS) * 1e-9)
            if self.mode == "sleep":
                return not stopped()
        spins = 0
        while perf() < deadline_ns:
            spins += 1
            if not spins & 0x3FF and stopped():
                return False
        return True


__all__ = ["DRIFT_FRAMES", "MAX_TIMED_FRAMES", "ErrorTally", "ReplayTiming", "TimingRecorder", "Waiter"]
