"""The progress line of ``rig run`` on a terminal (rig/cli/progress.py): shown on a tty, redrawn by its
own thread from the loop's stats windows, cleared before the summary; never with ``-q`` or a pipe."""

from __future__ import annotations

import io
import os
import pty
import re
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from rig.cli.progress import CLEAR, ProgressLine, RunProgress

ROOT = Path(__file__).resolve().parents[1]
RUN = [sys.executable, "-m", "rig", "run", str(ROOT / "configs" / "emfs_fuel.yaml"), "--clock", "wall",
       "--duration", "2.5", "--no-log"]
LINE = re.compile(r"\r\x1b\[Krig run: (\d+\.\d) / 2\.5 s  (\d+\.\d\d)x real time  late p99 [\d.]+ us "
                  r"\(worst [\d.]+ us\)  E2E errors 0  timeouts 0")


def on_a_tty(argv: list[str]) -> tuple[int, str]:
    """``argv`` with stdout on a pseudo-terminal: (exit code, everything it wrote there)."""
    leader, follower = pty.openpty()
    proc = subprocess.Popen(argv, stdout=follower, stderr=subprocess.PIPE, cwd=ROOT)
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 65536)
        except OSError:  # the terminal's other end closed: the process has exited
            break
        if not data:
            break
        chunks.append(data)
    os.close(leader)
    return proc.wait(timeout=60), b"".join(chunks).decode(errors="replace")


def test_rig_run_on_a_terminal_shows_progress_and_clears_it_before_the_summary() -> None:
    code, text = on_a_tty(RUN)
    assert code == 0, text
    lines = LINE.findall(text)
    assert lines, text
    assert {sim for sim, _ in lines} <= {"1.0", "2.0"}  # the schedule time of the stats windows
    assert all(0.2 < float(rtf) < 5 for _, rtf in lines)  # the wall clock: about 1x
    summary = text.index("cycles 2500")
    assert text[:summary].endswith(CLEAR)  # cleared before the summary's first line
    assert "rig run:" not in text[summary:]


def test_no_progress_with_q_or_on_a_pipe() -> None:
    code, text = on_a_tty([*RUN, "-q"])
    assert code == 0 and "rig run:" not in text
    piped = subprocess.run(RUN, capture_output=True, text=True, cwd=ROOT, timeout=60, check=False)
    assert piped.returncode == 0 and "rig run:" not in piped.stdout and "cycles 2500" in piped.stdout


def window(cycles: int, p99_us: float, **counts: int) -> dict[str, object]:
    return {"final": False, "cycles": cycles, "lateness_us": {"p99": p99_us}, "timeouts": counts.get("timeouts", 0),
            "e2e_errors": counts.get("e2e", 0)}


def test_run_progress_renders_the_last_window_and_keeps_the_worst(monkeypatch: pytest.MonkeyPatch) -> None:
    now = [100.0]
    monkeypatch.setattr("rig.cli.progress.time.monotonic", lambda: now[0])
    p = RunProgress(duration_s=None)
    p.period_ns = 1_000_000
    assert p.render() is None  # nothing before the first window
    now[0] = 102.0
    p.stats(0, window(4000, 48.0))  # 4 s of schedule in 2 s of wall time
    now[0] = 103.5
    p.stats(0, window(6000, 21.0, timeouts=2, e2e=3))
    p.stats(0, {**window(9999, 999.0), "final": True})  # the run's summary record: not a window
    now[0] = 110.0  # later redraws of the same window do not change its rate
    assert p.render() == "rig run: 6.0 s  1.71x real time  late p99 21 us (worst 48 us)  E2E errors 3  timeouts 2"


def test_progress_line_draws_from_its_thread_and_clears_once() -> None:
    out = io.StringIO()
    texts = iter(["a", None, "b"])
    both = threading.Event()

    def render() -> str | None:
        t = next(texts, None)
        if t == "b":
            both.set()
        return t

    with ProgressLine(out, render, period_s=0.01) as line:
        assert both.wait(10)
    assert out.getvalue() == f"{CLEAR}a{CLEAR}b{CLEAR}"
    line.close()  # safe twice
    assert out.getvalue().endswith(CLEAR) and out.getvalue().count(CLEAR) == 3
