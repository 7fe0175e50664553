"""rig.stats.RunStats: per-cycle figures in histograms (constant memory), the /rig/stats window over
the cycles since the last one, the summary and its text as before, and the loop using them."""

from __future__ import annotations

import random
import sys
from typing import Any

from emfs_config import emfs

from rig.clock import VirtualClock
from rig.histogram import LatencyHistogram
from rig.loop import Rig
from rig.sinks import MemorySink
from rig.stats import RunStats, percentiles_us

#: the keys of a /rig/stats window record (those the loop wrote before, and the window's late count)
WINDOW_KEYS = ["final", "cycles", "lateness_us", "exec_us", "overruns", "frames_in", "frames_out",
               "decode_errors", "timeouts", "e2e_errors", "late_over_500us"]
SUMMARY_KEYS = ["clock", "cycles", "period_us", "sim_time_s", "wall_time_s", "real_time_factor",
                "lateness_us", "exec_us", "overruns", "cycles_skipped", "overrun_events",
                "late_over_500us_per_10k", "frames_in", "frames_in_local", "frames_out", "frames_forwarded",
                "frames_unknown", "frames_ignored", "error_frames", "decode_errors", "frames_bad",
                "frames_conflict", "frames_extra", "range_errors", "rx_deferred", "rx_dropped", "send_errors",
                "e2e_errors", "timeouts", "stopped_by"]


def test_percentiles_us_of_a_list_is_exact_nearest_rank() -> None:
    values = list(range(1, 1001))  # 1..1000 ns
    random.Random(1).shuffle(values)
    assert percentiles_us(values) == {"p50": 0.5, "p99": 0.99, "p99.9": 0.999, "max": 1.0}
    assert percentiles_us([]) == {"p50": 0.0, "p99": 0.0, "p99.9": 0.0, "max": 0.0}


def test_record_cycle_counts_late_cycles_and_fills_both_histograms() -> None:
    st = RunStats(period_ns=1_000_000, clock="wall")
    for late in (10_000, 500_000, 500_001, 3_000_000):
        st.record_cycle(late, 200_000)
    st.cycles = 4
    assert st.late_over_500us == 2  # more than 500 µs late: 500 001 and 3 ms, not 500 000
    assert st.lateness.count == 4 and st.lateness.max_ns == 3_000_000
    assert st.execution.count == 4 and st.execution.total_ns == 800_000
    s = st.summary()
    assert s["lateness_us"]["max"] == 3000.0 and s["late_over_500us_per_10k"] == 5000.0
    assert abs(s["exec_us"]["p50"] - 200.0) <= 200.0 / 256


def test_window_covers_the_cycles_since_the_last_window_and_the_totals_everything() -> None:
    st = RunStats(period_ns=1_000_000, clock="wall")
    for _ in range(100):
        st.record_cycle(2_000_000, 50_000)
    st.cycles = 100
    first = st.window()
    for _ in range(100):
        st.record_cycle(10_000, 400_000)
    st.cycles = 200
    second = st.window()
    assert list(first) == list(second) == WINDOW_KEYS
    assert first["final"] is False and first["cycles"] == 100 and second["cycles"] == 200
    assert first["lateness_us"]["max"] == 2000.0 and first["late_over_500us"] == 100
    assert second["lateness_us"]["max"] == 10.0 and second["late_over_500us"] == 0
    assert second["exec_us"]["max"] == 400.0 and abs(second["exec_us"]["p50"] - 400.0) <= 400.0 / 256
    # the run's totals: both windows, and what came after the last one
    st.record_cycle(7_000_000, 1_000)
    assert st.lateness.count == 201 and st.lateness.max_ns == 7_000_000
    assert st.execution.count == 201 and st.execution.total_ns == 100 * 50_000 + 100 * 400_000 + 1_000
    assert st.late_over_500us == 101
    third = st.window()
    assert third["lateness_us"]["max"] == 7000.0 and third["late_over_500us"] == 1


def test_lateness_is_a_snapshot() -> None:
    st = RunStats()
    st.record_cycle(1_000, 1_000)
    snap = st.lateness
    snap.record(9_000_000)
    assert st.lateness.max_ns == 1_000 and isinstance(snap, LatencyHistogram)


def test_summary_and_format_keep_their_keys_and_text() -> None:
    st = RunStats(period_ns=1_000_000, clock="wall", cycles=3, frames_in=5, frames_out=6, stopped_by="SIGINT")
    for late in (100, 200, 900_000):
        st.record_cycle(late, 150_000)
    s = st.summary()
    assert list(s) == SUMMARY_KEYS
    assert s["lateness_us"] == {"p50": 0.2, "p99": 900.0, "p99.9": 900.0, "max": 900.0}
    lines = st.format().splitlines()
    assert lines[0] == ("cycles 3 at 1000 us (wall clock), sim 0.000 s, wall 0.000 s, 0.0x real time, "
                        "stopped by SIGINT")
    assert lines[1] == ("lateness us  p50      0.2  p99    900.0  p99.9    900.0  max    900.0"
                        "   >500us per 10k: 3333.3")
    assert lines[2].startswith("exec us      p50    150.") and lines[2].endswith("   overruns: 0")
    assert lines[3] == ("frames in 5 (from roles of this process 0, not used here 0, not in the DBC 0)  "
                        "out 6  error frames 0  decode errors 0  E2E errors 0  timeouts 0")
    assert len(lines) == 4
    st.overruns, st.cycles_skipped, st.overrun_events = 4, 120, 2
    st.frames_forwarded, st.frames_bad, st.frames_replayed, st.error = 3, 1, 9, "RunError: x"
    st.e2e = {"OK": 3, "WRONG_CRC": 2}
    s = st.summary()
    assert s["cycles_skipped"] == 120 and s["overrun_events"] == 2 and s["frames_replayed"] == 9
    assert s["e2e_errors"] == {"WRONG_CRC": 2} and s["error"] == "RunError: x"
    lines = st.format().splitlines()
    assert lines[2].endswith("   overruns: 4 (120 cycles skipped in 2 stalls)")
    assert "  out 6  forwarded 3  error frames 0" in lines[3] and "E2E errors {'WRONG_CRC': 2}" in lines[3]
    assert lines[4:] == ["bad input: frames bad 1", "error: RunError: x"]


def _stats_size(st: Any) -> int:
    """Bytes held by a RunStats' containers (arrays, dicts, histograms' counters; not its numbers)."""
    total = 0
    for value in vars(st).values():
        if isinstance(value, int | float | str):
            continue
        total += sys.getsizeof(value)
        if isinstance(value, LatencyHistogram):
            total += sys.getsizeof(value._counts)
    return total


def test_the_loop_keeps_its_statistics_in_constant_memory() -> None:
    """Before the histograms the loop appended 16 bytes a cycle (58 MB an hour at 1 kHz)."""
    sink = MemorySink()
    with Rig(emfs("stats_memory"), clock=VirtualClock(), log_path=False, sinks=[sink]) as rig:
        rig.step(1000)
        size = _stats_size(rig.stats)
        rig.step(20_000)
        assert _stats_size(rig.stats) == size
        st = rig.stats
    assert isinstance(st, RunStats)
    assert st.lateness.count == st.execution.count == st.cycles == 21_000
    windows = [r.values for r in sink.stats_records if not r.values["final"]]
    assert len(windows) == 21 and all(list(w) == WINDOW_KEYS for w in windows)
    assert sink.summary is not None and list(sink.summary) == SUMMARY_KEYS
