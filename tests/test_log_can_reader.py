"""python-can reads rig logs: ``can.LogReader("run.mcap")``, ``can.player`` and ``can.logconvert``
through the ``.mcap`` reader registered in the ``can.io.message_reader`` entry-point group."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import uuid
from pathlib import Path

import can
import can.logconvert
import can.player
import pytest

from rig.errors import LogError
from rig.log import RunLogWriter, iter_frames
from rig.log.can_reader import McapReader

ROOT = Path(__file__).resolve().parents[1]
T0 = 1_700_000_000_000_000_000


def _write(path: Path, n: int = 40, *, chunk_size: int = 1024) -> None:
    """``n`` frames 1 ms apart: rx/tx, 11/29-bit, every 7th CAN FD, one remote, one error frame."""
    with RunLogWriter(path, chunk_size=chunk_size) as w:
        for i in range(n):
            t = T0 + i * 1_000_000
            if i == 5:
                w.frame(t, "rx", 0x80, bytes(8), is_error=True)
            elif i == 6:
                w.frame(t, "tx", 0x321, b"", is_remote=True, dlc=2, channel="ecu")
            elif i % 7 == 0:
                w.frame(t, "rx", 0x400 + i, bytes([i & 0xFF] * 12), is_fd=True, bitrate_switch=True,
                        channel="plant", message="Fd")
            elif i % 2:
                w.frame(t, "tx", 0x18DA00F1 + i, bytes([i & 0xFF, 0xAA]), is_extended=True, channel="ecu")
            else:
                w.frame(t, "rx", 0x100 + i, bytes([i & 0xFF, 1, 2, 3]), channel="plant",
                        message="DECU_FuelCmd")
            w.signals(t, "DECU_FuelCmd", {"FuelMeterCmd": i * 0.5})


@pytest.fixture
def log(tmp_path: Path) -> Path:
    path = tmp_path / "run.mcap"
    _write(path)
    return path


def _key(m: can.Message) -> tuple[object, ...]:
    return (m.arbitration_id, m.is_extended_id, m.is_fd, m.bitrate_switch, m.is_remote_frame,
            m.is_error_frame, m.dlc, bytes(m.data))


def _open_fds_on(path: Path) -> int:
    target = str(path.resolve())
    n = 0
    for fd in os.listdir("/proc/self/fd"):
        try:
            if os.readlink(f"/proc/self/fd/{fd}") == target:
                n += 1
        except OSError:
            pass
    return n


def test_log_reader_finds_the_plugin(log: Path) -> None:
    with can.LogReader(log) as reader:
        assert isinstance(reader, McapReader)
        got = list(reader)
    want = list(iter_frames(log))
    assert len(got) == 40
    assert [(_key(m), m.timestamp, m.channel, m.is_rx) for m in got] == [
        (_key(m), m.timestamp, m.channel, m.is_rx) for m in want
    ]
    assert got[0].timestamp == T0 / 1e9 and got[1].channel == "ecu" and got[1].is_rx is False


def test_reader_closes_its_file_and_stop_is_safe_twice(log: Path) -> None:
    reader = can.LogReader(log)
    first = next(iter(reader))
    assert first.arbitration_id == 0x400 and _open_fds_on(log) == 1
    reader.stop()
    assert _open_fds_on(log) == 0
    reader.stop()
    assert list(reader) == []
    with McapReader(log) as again:
        assert sum(1 for _ in again) == 40
    again.stop()
    assert _open_fds_on(log) == 0


def test_unreadable_file_is_one_line_error(tmp_path: Path) -> None:
    bad = tmp_path / "notes.mcap"
    bad.write_text("hello\n")
    with pytest.raises(LogError) as info:
        can.LogReader(bad)
    assert "\n" not in str(info.value) and "notes.mcap" in str(info.value)
    assert "not an MCAP file" in str(info.value)
    with pytest.raises(LogError, match=r"missing\.mcap: cannot open log"):
        can.LogReader(tmp_path / "missing.mcap")


def test_truncated_log_reads_what_is_there(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "long.mcap"
    _write(path, n=600)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with caplog.at_level(logging.WARNING, logger="rig.log.can_reader"), can.LogReader(cut) as reader:
        got = list(reader)
    assert 0 < len(got) < 600
    assert [_key(m) for m in got] == [_key(m) for m in list(iter_frames(path))[: len(got)]]
    assert isinstance(reader, McapReader) and reader.problems
    warnings = [r.getMessage() for r in caplog.records if r.name == "rig.log.can_reader"]
    assert warnings == reader.problems and all("cut.mcap" in w for w in warnings)


def test_can_player_replays_onto_a_virtual_bus(log: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    channel = f"rig-replay-{uuid.uuid4().hex}"
    with can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as bus:
        monkeypatch.setattr(sys, "argv", ["can.player", "-i", "virtual", "-c", channel, "--fd",
                                          "--ignore-timestamps", str(log)])
        can.player.main()
        received: list[can.Message] = []
        while (m := bus.recv(timeout=0.5)) is not None:
            received.append(m)
    assert "Can LogReader" in capsys.readouterr().out
    sent = [m for m in iter_frames(log) if not m.is_error_frame]  # the player skips error frames
    assert len(received) == len(sent) == 39
    assert [_key(m) for m in received] == [_key(m) for m in sent]


def test_can_logconvert_to_asc_and_candump(log: Path, tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    frames = list(iter_frames(log))
    asc = tmp_path / "out.asc"
    monkeypatch.setattr(sys, "argv", ["can.logconvert", str(log), str(asc)])
    can.logconvert.main()
    text = asc.read_text()
    assert "base hex  timestamps absolute" in text
    # first frame: CAN FD rx on channel "plant" (no number -> ASC channel 1), 12 bytes
    assert "CANFD   1 Rx        400                                   1 0 9 12 00 00 00" in text
    assert " 1  18DA00F2x       Tx   d 2 01 AA\n" in text
    back = list(can.ASCReader(asc))
    assert len(back) == len(frames)
    assert [(m.arbitration_id, bytes(m.data), m.is_rx) for m in back if not m.is_error_frame] == [
        (m.arbitration_id, bytes(m.data), m.is_rx) for m in frames if not m.is_error_frame
    ]

    dump = tmp_path / "out.log"
    monkeypatch.setattr(sys, "argv", ["can.logconvert", str(log), str(dump)])
    can.logconvert.main()
    lines = dump.read_text().splitlines()
    assert len(lines) == 40
    assert lines[0] == "(1700000000.000000) plant 400##1000000000000000000000000 R"
    assert lines[1] == "(1700000000.001000) ecu 18DA00F2#01AA T"
    assert lines[2] == "(1700000000.002000) plant 102#02010203 R"
    assert lines[6] == "(1700000000.006000) ecu 321#R T"
    back_dump = list(can.CanutilsLogReader(dump))

    def no_rtr_dlc(m: can.Message) -> tuple[object, ...]:  # python-can's candump keeps no RTR dlc
        key = _key(m)
        return key[:6] + key[7:] if m.is_remote_frame else key

    assert [no_rtr_dlc(m) for m in back_dump if not m.is_error_frame] == [
        no_rtr_dlc(m) for m in frames if not m.is_error_frame
    ]


def test_logconvert_in_a_fresh_process(log: Path, tmp_path: Path) -> None:
    """The entry point is found by a plain ``python -m can.logconvert`` (installed package)."""
    out = tmp_path / "fresh.log"
    proc = subprocess.run([sys.executable, "-m", "can.logconvert", str(log), str(out)],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert len(out.read_text().splitlines()) == 40
