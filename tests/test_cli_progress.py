"""The progress line of ``rig run`` on a terminal (rig/cli/progress.py): shown on a tty, redrawn by its
own thread from the loop's stats windows, cleared before the summary; never with ``-q`` or a pipe."""

from __future__ import annotations

import io
import math
import os
import pty
import re
import select
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from rig.cli.progress import CLEAR, ProgressLine, RunProgress

ROOT = Path(__file__).resolve().parents[1]
RUN = [sys.executable, "-m", "rig", "run", str(ROOT / "configs" / "emfs_fuel.yaml"), "--clock", "wall",
       "--duration", "2.5", "--no-log"]
LINE = re.compile(r"\r\x1b\[Krig run: (\d+\.\d) / 2\.5 s  (\d+\.\d\d)x real time  late p99 [\d.]+ us "
                  r"\(worst [\d.]+ us\)  E2E errors 0  timeouts 0")


def on_a_tty(argv: list[str], *, keys: list[bytes] | None = None, after: bytes = b"#0 ",
             key_every_s: float = 0.3, timeout_s: float = 90) -> tuple[int, str]:
    """``argv`` with stdout on a pseudo-terminal: (exit code, everything it wrote there). ``keys``:
    stdin is the terminal too, and once the program has written ``after`` these keys are typed,
    one every ``key_every_s`` [s]. A program still running after ``timeout_s`` is killed (a hang
    fails the test, with what it wrote)."""
    leader, follower = pty.openpty()
    proc = subprocess.Popen(argv, stdout=follower, stdin=follower if keys is not None else None,
                            stderr=subprocess.PIPE, cwd=ROOT)
    os.close(follower)
    chunks: list[bytes] = []
    pending = list(keys or [])
    next_key = math.inf
    deadline = time.monotonic() + timeout_s
    while True:
        now = time.monotonic()
        if now > deadline:
            proc.kill()
            break
        if pending and now >= next_key:
            os.write(leader, pending.pop(0))
            next_key = now + key_every_s
        ready, _, _ = select.select([leader], [], [], min(0.05, max(0.0, deadline - now)))
        if not ready:
            continue
        try:
            data = os.read(leader, 65536)
        except OSError:  # the terminal's other end closed: the process has exited
            break
        if not data:
            break
        chunks.append(data)
        if pending and next_key == math.inf and after in b"".join(chunks):
            next_key = time.monotonic() + key_every_s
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


# ---------------------------------------------------------------------- rig log export
EXPORT_LINE = re.compile(r"\r\x1b\[Krig log export: ([\d,]+) / ([\d,]+) messages  (\d+\.\d) / 90\.0 s of log  \((\d+) %\)")


def emfs_fuel_log(factory: pytest.TempPathFactory, seconds: int) -> Path:
    """A log of ``seconds`` [s] of the EMFS fuel rig in virtual time, written by ``rig run``."""
    path = factory.mktemp("progress") / f"emfs_fuel_{seconds}s.mcap"
    done = subprocess.run([sys.executable, "-m", "rig", "run", str(ROOT / "configs" / "emfs_fuel.yaml"), "--clock",
                           "virtual", "--duration", str(seconds), "--log", str(path), "-q"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return path


@pytest.fixture(scope="module")
def long_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """90 s of the EMFS rig in virtual time (~40,000 signal messages: its CSV export takes ~1 s)."""
    return emfs_fuel_log(tmp_path_factory, 90)


def export(log: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "rig", "log", "export", str(log), *extra]


def test_log_export_on_a_terminal_shows_progress_and_clears_it_before_the_report(long_log: Path,
                                                                                   tmp_path: Path) -> None:
    from rig.log.reader import read_info

    signals = sum(c.count for c in read_info(long_log).channels if c.topic.startswith("/signals/"))
    code, text = on_a_tty(export(long_log, "-o", str(tmp_path / "out.csv")))
    assert code == 0, text
    lines = [(int(n.replace(",", "")), int(total.replace(",", "")), float(at), int(share))
             for n, total, at, share in EXPORT_LINE.findall(text)]
    assert lines, text
    assert all(total == signals for _, total, _, _ in lines)  # the count from the log's summary
    assert [n for n, *_ in lines] == sorted(n for n, *_ in lines) and all(0 < n <= signals for n, *_ in lines)
    assert all(abs(share - 100 * at / 90) <= 1 for _, _, at, share in lines)  # the share of the log's span
    report = text.index("wrote ")
    assert text[:report].endswith(CLEAR) and "rig log export:" not in text[report:]


def test_export_progress_of_a_log_never_closed(long_log: Path, tmp_path: Path) -> None:
    """A log cut before its summary (a killed writer): the line has the span of its chunks' headers
    and no total (counting would read the log twice); the export exits 1 (the damage is said on
    stderr, tests/test_bad_logs.py)."""
    data = long_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 3 // 4])
    code, text = on_a_tty(export(cut, "-o", str(tmp_path / "out.csv")))
    lines = re.findall(r"\r\x1b\[Krig log export: ([\d,]+) messages  (\d+\.\d) / (\d+\.\d) s of log  \((\d+) %\)", text)
    assert code == 1 and lines, text  # exit 1: what it read is exported, the log's damage said
    spans = {float(span) for _, _, span, _ in lines}
    assert len(spans) == 1 and 50 < spans.pop() < 90  # the chunks' span: most of the 90 s, not all


def test_no_export_progress_with_q_a_pipe_or_the_export_on_stdout(long_log: Path, tmp_path: Path) -> None:
    out = str(tmp_path / "out.log")
    code, text = on_a_tty(export(long_log, "--format", "candump", "-o", out, "-q"))
    assert code == 0 and text == ""  # -q: no line, no report
    piped = subprocess.run(export(long_log, "--format", "candump", "-o", out), capture_output=True, text=True,
                           cwd=ROOT, timeout=120, check=False)
    assert piped.returncode == 0 and "rig log export:" not in piped.stdout and "\x1b" not in piped.stdout
    assert piped.stdout.startswith("wrote ") and " frames (candump)" in piped.stdout
    code, text = on_a_tty(export(long_log, "--format", "candump", "-o", "-"))
    assert code == 0 and "rig log export:" not in text and CLEAR not in text  # the export itself is on stdout
    assert text.startswith("(") and text.count("\n") == int(piped.stdout.split()[1])  # candump lines only


def test_export_progress_renders_the_position() -> None:
    from rig.cli.progress import ExportProgress
    from rig.log.export import ExportPosition

    at = ExportPosition()
    start = 1_700_000_000_000_000_000
    p = ExportProgress(at, "frames", total=4_000, start_ns=start, end_ns=start + 60_000_000_000)
    assert p.render() is None  # nothing read yet
    at.records, at.log_time_ns = 1_234, start + 12_000_000_000
    assert p.render() == "rig log export: 1,234 / 4,000 frames  12.0 / 60.0 s of log  (20 %)"
    at.records, at.log_time_ns = 4_100, start + 61_000_000_000  # a log that grew past its summary
    assert p.render() == "rig log export: 4,100 / 4,000 frames  60.0 / 60.0 s of log  (100 %)"
    unknown = ExportProgress(at, "messages")  # no span: log time from the first record seen
    at.records, at.log_time_ns = 10, start + 5_000_000_000
    assert unknown.render() == "rig log export: 10 messages  0.0 s of log"
    at.records, at.log_time_ns = 20, start + 7_500_000_000
    assert unknown.render() == "rig log export: 20 messages  2.5 s of log"


# ---------------------------------------------------------------------- rig replay
REPLAY_LINE = re.compile(r"\r\x1b\[Krig replay: ([\d,]+) / 940 frames(  pass (\d)/2)?  (\d+\.\d) / 2\.0 s  "
                         r"late p99 [\d.]+ us")


@pytest.fixture(scope="module")
def short_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """2 s of the EMFS rig in virtual time: 940 frames, the last at 1.99 s."""
    return emfs_fuel_log(tmp_path_factory, 2)


def replay(log: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "rig", "replay", str(log), "--bus", f"local:progress-{os.getpid()}", *extra]


def test_rig_replay_on_a_terminal_shows_progress_and_clears_it_before_the_report(short_log: Path) -> None:
    code, text = on_a_tty(replay(short_log))
    assert code == 0, text
    lines = [(int(n.replace(",", "")), float(at)) for n, _, _, at in REPLAY_LINE.findall(text)]
    assert len(lines) >= 3, text  # ~2 s of replay, a redraw every 0.2 s
    assert lines == sorted(lines) and all(0 < n <= 940 and at <= 2.0 for n, at in lines)
    assert all(abs(at - n / 470) < 0.1 for n, at in lines)  # 470 frames a second of log
    report = text.index("replay: 940 frames sent")
    assert text[:report].endswith(CLEAR) and "rig replay: " not in text[report:]


def test_rig_replay_progress_counts_the_loop_passes(short_log: Path) -> None:
    code, text = on_a_tty(replay(short_log, "--loop", "2", "--speed", "2"))
    assert code == 0, text
    passes = [p for _, _, p, _ in REPLAY_LINE.findall(text.replace("/ 1,880 frames", "/ 940 frames"))]
    assert passes and set(passes) <= {"1", "2"} and "2" in passes, text
    assert passes == sorted(passes)


def test_no_replay_progress_with_q_a_pipe_or_step_mode(short_log: Path) -> None:
    code, text = on_a_tty(replay(short_log, "-q"))
    assert code == 0 and "rig replay:" not in text and CLEAR not in text
    piped = subprocess.run(replay(short_log), capture_output=True, text=True, cwd=ROOT, timeout=60, check=False)
    assert piped.returncode == 0 and "\x1b" not in piped.stdout and "replay: 940 frames sent" in piped.stdout
    # step mode on a terminal: a frame per key, already printed one by one; a key every 0.3 s, then q
    code, text = on_a_tty(replay(short_log, "--step"), keys=[b" "] * 4 + [b"q"], key_every_s=0.3)
    assert code == 130, text
    assert text.count("#") >= 4 and CLEAR not in text, text


def test_replay_position_and_error_tally() -> None:
    import numpy as np

    from rig.bus import open_bus, parse_bus_spec
    from rig.cli.progress import ReplayProgress
    from rig.replay.frames import FrameTableBuilder
    from rig.replay.player import Player
    from rig.replay.select import Selection, make_schedule, select
    from rig.replay.timing import ErrorTally, TimingRecorder

    builder = FrameTableBuilder()
    for i in range(100):  # 100 frames, 10 ms apart, 1 s after the epoch
        builder.add(1_000_000_000 + i * 10_000_000, 0x100, 0, 1, b"\x01")
    table = builder.build()
    schedule = make_schedule(table, select(table, Selection(), []), speed=1, loops=3)
    with open_bus(parse_bus_spec("local:progress-position")) as bus, Player(table, schedule, bus) as player:
        progress = ReplayProgress(player)
        assert progress.render() is None  # nothing sent yet
        player.timing.frames_sent, player.timing.frames_failed = 149, 1  # the loop's own counters
        pos = player.position()
        assert (pos.frames_done, pos.frames_total, pos.log_ns, pos.log_end_ns, pos.pass_index, pos.passes) == \
            (150, 300, 490_000_000, 990_000_000, 1, 3)
        player.recorder = TimingRecorder(300)
        for e in (1_000, 2_000, 30_000):
            player.recorder.add(e)
        assert progress.render() == "rig replay: 150 / 300 frames  pass 2/3  0.5 / 1.0 s  late p99 30 us"
    tally = ErrorTally()
    rng = np.random.default_rng(7)
    errors = rng.exponential(20_000, 10_000).astype(np.int64) - 50  # a few early (negative) frames
    tally.add(errors[:3_000])
    tally.add(errors[3_000:])
    ordered = np.sort(np.maximum(errors, 0))
    for q in (0.5, 0.99, 1.0):
        exact = ordered[max(0, int(np.ceil(q * len(ordered))) - 1)] / 1000
        assert abs(tally.percentile_us(q) - exact) <= exact * 0.004 + 0.001
    recorder = TimingRecorder(8)  # a ring of 8: a reader far behind gets the last 8
    for e in range(20):
        recorder.add(e)
    new, count = recorder.errors_since(5)
    assert count == 20 and new.tolist() == list(range(12, 20))
    new, count = recorder.errors_since(17)
    assert new.tolist() == [17, 18, 19] and recorder.errors_since(20)[0].tolist() == []


AGAINST_LINE = re.compile(r"rig replay against: ([\d.]+) / ([\d.]+) s  ([\d.]+)x real time  E2E errors \d+  timeouts \d+")


def test_replay_against_the_models_shows_the_log_time_replayed() -> None:
    """``rig replay LOG --against CONFIG`` (virtual time) on a terminal: log time replayed / the log's
    length, the real-time factor, no lateness (there is none in virtual time); cleared before the
    table; none with -q."""
    argv = [sys.executable, "-m", "rig", "replay", "tests/data/emfs_fuel_bench.mcap", "--against", "configs/emfs_fuel.yaml",
            "--limits", "tests/data/emfs_fuel.replay.yaml"]
    code, text = on_a_tty(argv)
    assert code == 0, text
    lines = [(float(at), float(total)) for at, total, _ in AGAINST_LINE.findall(text)]
    assert lines, text
    assert all(total == 12.0 and 0 < at <= total for at, total in lines)  # the bench log is 12 s long
    table = text.index("replay emfs_fuel_bench.mcap against emfs_fuel")
    assert text[:table].endswith(CLEAR) and "rig replay against:" not in text[table:]
    code, text = on_a_tty([*argv, "-q"])
    assert code == 0 and "rig replay against:" not in text
