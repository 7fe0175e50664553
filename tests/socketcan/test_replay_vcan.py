"""``rig replay`` onto real SocketCAN (vcan0): every frame of a small log arrives, in order, intact.

Run with ``tests/socketcan/run-in-vm -q -k replay`` (a VM with a real kernel where this one has no
vcan; see tests/socketcan/README.md). Each test skips where there is no vcan0. The receivers are
other processes: can-utils ``candump -L``, and the raw AF_CAN socket of bench/replay_capture.py
(kernel timestamps). No timing assertions (under TCG emulation a Python process needs seconds
to start and its sends run late); the replay's timing is bench/bench_replay.py's concern.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest
from vcan import CHANNEL

ROOT = Path(__file__).resolve().parents[2]
MARKER_ID = 0x7FE  # the tests' start/end markers (not an id of the log)
TIMEOUT_S = 180.0  # a Python process under emulation: seconds of imports, then the replay

pytestmark = pytest.mark.socketcan


def frames() -> list[can.Message]:
    """300 frames over 0.3 s: standard and extended ids, every classic length, remote frames;
    byte 0-1 of each payload (when it has 2) its index."""
    out = []
    for k in range(300):
        t = 1_767_225_600 + k * 0.001
        if k % 50 == 7:
            out.append(can.Message(timestamp=t, arbitration_id=0x321, is_remote_frame=True, dlc=k % 9,
                                   channel="can0"))
            continue
        ext = k % 3 == 0
        ident = (0x18FF0000 | k) if ext else 0x100 + (k % 0x40)
        size = 2 + k % 7
        data = k.to_bytes(2, "big") + bytes((k + i) & 0xFF for i in range(size - 2))
        out.append(can.Message(timestamp=t, arbitration_id=ident, is_extended_id=ext, data=data,
                               channel="can0"))
    out.append(can.Message(timestamp=1_767_225_600.5, arbitration_id=0x0AB, data=b"", channel="can0"))
    return out


def key(m: can.Message) -> tuple[int, bool, bool, int, bytes]:
    return (m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.dlc,
            b"" if m.is_remote_frame else bytes(m.data))


def write_log(path: Path, messages: list[can.Message]) -> list[can.Message]:
    """The frames as candump .log (python-can's writer); what the log holds, read back (a remote
    frame's length is not kept in this format)."""
    with can.CanutilsLogWriter(path) as writer:
        for m in messages:
            writer.on_message_received(m)
    with can.CanutilsLogReader(path) as reader:
        return list(reader)


def rig_env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}


def replay(log: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rig", "replay", str(log), "--bus", f"socketcan:{CHANNEL}", *extra],
                          cwd=ROOT, env=rig_env(), capture_output=True, text=True, timeout=TIMEOUT_S, check=False)


def send_marker(data: bytes) -> None:
    with can.Bus(interface="socketcan", channel=CHANNEL) as bus:
        bus.send(can.Message(arbitration_id=MARKER_ID, is_extended_id=False, data=data))


def wait_for_marker(path: Path, data: bytes, deadline_s: float) -> list[can.Message]:
    """Send the marker until it shows up in candump's log; the frames logged so far."""
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        send_marker(data)
        time.sleep(0.2)
        with can.CanutilsLogReader(path) as reader:
            got = list(reader)
        if any(m.arbitration_id == MARKER_ID and bytes(m.data) == data for m in got):
            return got
    raise AssertionError(f"candump never logged the marker {data!r} in {deadline_s} s")


@pytest.mark.skipif(shutil.which("candump") is None, reason="can-utils missing (apt-get install can-utils)")
def test_replay_reaches_candump_in_order(tmp_path: Path) -> None:
    log = tmp_path / "small.log"
    sent = write_log(log, frames())
    dump = tmp_path / "candump.log"
    with dump.open("w") as out:
        candump = subprocess.Popen(["candump", "-L", CHANNEL], stdout=out, stderr=subprocess.PIPE)
    try:
        wait_for_marker(dump, b"start", 30.0)
        result = replay(log)
        assert result.returncode == 0, result.stderr
        assert f"{len(sent)} of {len(sent)} frames" in result.stdout
        got = wait_for_marker(dump, b"end", 30.0)
    finally:
        candump.terminate()
        candump.wait(timeout=10)
    start = max(i for i, m in enumerate(got) if m.arbitration_id == MARKER_ID and bytes(m.data) == b"start")
    stop = min(i for i, m in enumerate(got) if m.arbitration_id == MARKER_ID and bytes(m.data) == b"end")
    between = [m for m in got[start + 1 : stop] if m.arbitration_id != MARKER_ID]
    assert [key(m) for m in between] == [key(m) for m in sent]  # all of them, in order, intact


def test_replay_seen_by_a_raw_socket_receiver_with_kernel_stamps(tmp_path: Path) -> None:
    """bench/replay_capture.py (the bench's receiver) in another process: the selected frames
    (--ids) at --speed 4 arrive complete and in order; their kernel stamps never go backwards."""
    log = tmp_path / "small.log"
    sent = write_log(log, frames())
    out = tmp_path / "capture.npz"
    receiver = subprocess.Popen([sys.executable, str(ROOT / "bench" / "replay_capture.py"), "can", CHANNEL,
                                 "--out", str(out)], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
    try:
        assert receiver.stdout is not None
        assert receiver.stdout.readline().strip() == "ready"
        result = replay(log, "--speed", "4", "--ids", "0x100-0x13F", "-q")
        assert result.returncode == 0, result.stderr
        summary_text, err = receiver.communicate("stop\n", timeout=TIMEOUT_S)
    finally:
        if receiver.poll() is None:
            receiver.kill()
            receiver.wait()
    assert receiver.returncode == 0, err
    summary = json.loads(summary_text.strip().splitlines()[-1])
    assert summary["bad"] == 0 and summary["dropped"] == 0
    expected = [m for m in sent if not m.is_extended_id and 0x100 <= m.arbitration_id <= 0x13F
                and not m.is_remote_frame]
    with np.load(out) as z:
        ids, index, ts = z["arbitration_id"].tolist(), z["index"].tolist(), z["ts_ns"]
    assert ids == [m.arbitration_id for m in expected]
    # replay_capture reads bytes 0-3 as the bench's frame index (-1 for shorter payloads)
    assert index == [int.from_bytes(m.data[:4], "big") if len(m.data) >= 4 else -1 for m in expected]
    assert np.all(np.diff(ts) >= 0)
