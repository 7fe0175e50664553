"""``rig monitor --live`` as a person uses it, in a real terminal (tmux): a wall-clock rig run with
``--live`` whose EMFS_Fuel sender goes silent (a ``silent`` fault), the monitor beside it: the values
the rig sends appear, the timeout turns the message's status red, ``q`` exits 0.

``RIG_SCREENSHOT=docs/monitor.png`` also writes the screen at the timeout as a PNG
(docs/make_monitor_screenshot.py: ANSI -> Rich SVG -> headless chromium).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from rich.text import Text

REPO = Path(__file__).resolve().parents[1]
#: when EMFS_Fuel goes silent [s of schedule time]: the monitor is up well before
SILENT_FROM_S = 8.0

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="needs tmux")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def silent_config(tmp_path: Path) -> Path:
    """configs/emfs_fuel.yaml in wall time, 60 s, EMFS_Fuel silent from SILENT_FROM_S on."""
    text = (REPO / "configs" / "emfs_fuel.yaml").read_text()
    text = text.replace("../dbc/", f"{REPO}/dbc/").replace("clock: virtual", "clock: wall")
    text = text.replace("duration_s: 30", "duration_s: 60")
    assert "faults:" not in text
    text += f"\nfaults:\n  - {{message: EMFS_Fuel, action: silent, from_s: {SILENT_FROM_S}}}\n"
    path = tmp_path / "emfs_silent.yaml"
    path.write_text(text)
    return path


def is_red(ansi_line: str, word: str) -> bool:
    """True when ``word`` in the line is drawn in a red foreground."""
    text = Text.from_ansi(ansi_line)
    start = text.plain.find(word)
    if start < 0:
        return False
    for span in text.spans:
        if span.start <= start < span.end:
            style = span.style
            color = style.color if not isinstance(style, str) else None
            if color is not None:
                r, g, b = color.get_truecolor()
                if r >= 150 and g < 110 and b < 110:
                    return True
    return False


def test_monitor_in_a_terminal(tmp_path: Path) -> None:
    port = free_port()
    config = silent_config(tmp_path)
    run = subprocess.Popen([sys.executable, "-m", "rig", "run", str(config), "--no-log", "-q",
                            "--live", f"127.0.0.1:{port}"], cwd=REPO, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    tmux = ["tmux", "-L", f"rig-mon-{uuid.uuid4().hex[:8]}"]
    rc = tmp_path / "rc"

    def screen(colours: bool = False) -> str:
        cmd = [*tmux, "capture-pane", "-p", "-t", "mon"] + (["-e"] if colours else [])
        return subprocess.run(cmd, capture_output=True, text=True).stdout

    def wait_for(check: str, timeout: float = 40) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            shown = screen()
            if check in shown:
                return shown
            assert run.poll() is None, f"the rig run ended: {run.returncode}"
            time.sleep(0.1)
        raise AssertionError(f"{check!r} never shown; screen:\n{screen()}")

    try:
        assert run.stdout is not None
        line = run.stdout.readline()  # the run says where it streams once its server listens
        assert f"ws://127.0.0.1:{port}" in line, line
        command = (f"cd {REPO} && {sys.executable} -m rig monitor --live {port}; echo $? > {rc}; sleep 60")
        subprocess.run([*tmux, "new-session", "-d", "-s", "mon", "-x", "160", "-y", "48", command], check=True,
                       env={**os.environ, "COLORTERM": "truecolor", "TERM": "xterm-256color"})
        wait_for("FuelFlow=")
        shown = wait_for("Quit")  # the footer comes with the screen's second frame
        assert "run emfs_fuel (wall clock" in shown and "receiving" in shown
        assert "EMFS_Fuel" in shown and "PowerLeverAngle=" in shown and "deg" in shown
        assert "Quit" in shown and "Freeze" in shown  # the footer's keys
        # the sender goes silent: its row says TIMEOUT, in red, and the event is listed
        wait_for("TIMEOUT", timeout=SILENT_FROM_S + 30)
        time.sleep(0.5)
        coloured = screen(colours=True)
        rows = [r for r in coloured.split("\n") if "EMFS_Fuel" in Text.from_ansi(r).plain
                and "TIMEOUT" in Text.from_ansi(r).plain]
        assert rows, coloured
        assert is_red(rows[0], "TIMEOUT"), rows[0]
        assert 'message "EMFS_Fuel" not received for' in screen()
        out = os.environ.get("RIG_SCREENSHOT")
        if out:
            sys.path.insert(0, str(REPO / "docs"))
            from make_monitor_screenshot import ansi_to_png

            ansi_to_png(coloured, REPO / out)
        # space freezes the view (the header says so), q quits with 0
        subprocess.run([*tmux, "send-keys", "-t", "mon", "Space"], check=True)
        wait_for("FROZEN", timeout=10)
        subprocess.run([*tmux, "send-keys", "-t", "mon", "q"], check=True)
        deadline = time.monotonic() + 20
        while not rc.exists() or not rc.read_text().strip():
            assert time.monotonic() < deadline, screen()
            time.sleep(0.1)
        assert rc.read_text().strip() == "0"
        assert "Traceback" not in screen()
    finally:
        subprocess.run([*tmux, "kill-server"], capture_output=True)
        if run.poll() is None:
            run.send_signal(signal.SIGINT)
            try:
                run.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                run.kill()
                run.communicate()
