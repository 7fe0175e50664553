"""MCAP run log: writer, reader (incl. truncated/killed files) and exports."""

from __future__ import annotations

import base64
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can
import pytest
from mcap.reader import make_reader

from rig.cli import main
from rig.errors import LogError
from rig.log import (
    RunLogWriter,
    export_asc,
    export_candump,
    export_csv,
    export_log,
    format_info,
    iter_messages,
    read_attachments,
    read_info,
    read_metadata,
)
from rig.log.reader import ChannelInfo, LogInfo

ROOT = Path(__file__).resolve().parents[1]
T0 = 1_700_000_000_123_456_789
DBC_TEXT = b'VERSION ""\n\nBU_: ECU\n'
CONFIG_TEXT = b"rig:\n  rate_hz: 1000\n"

# (direction, log_time_ns, id, data, flags) of every frame the sample log holds
FRAMES: list[tuple[str, int, int, bytes, dict[str, Any]]] = [
    ("rx", T0 + 0, 0x123, bytes.fromhex("DEADBEEF"), {"message": "EngineData"}),
    (
        "tx",
        T0 + 1_000,
        0x1ABCDEF0 & 0x1FFFFFFF,
        bytes.fromhex("0102030405060708"),
        {"is_extended": True},
    ),
    (
        "rx",
        T0 + 2_000,
        0x456,
        bytes(range(12)),
        {"is_fd": True, "bitrate_switch": True, "message": "FdMessage"},
    ),
    ("rx", T0 + 3_000, 0x80, bytes(8), {"is_error": True}),
    ("tx", T0 + 4_000, 0x7FF, b"", {"is_remote": True, "dlc": 4}),
    ("tx", T0 + 5_000, 0x001, b"\x00", {"channel": "can1"}),
]


def _write_sample(
    path: Path, *, compression: str = "zstd", chunk_size: int = 4096
) -> dict[str, int]:
    """A log with every kind of content; returns the expected count per topic."""
    with RunLogWriter(path, compression=compression, chunk_size=chunk_size) as w:
        w.add_metadata("run", {"run_id": "r-42", "operator": "ci"})
        w.add_attachment("vehicle.dbc", DBC_TEXT, media_type="text/x-dbc", log_time_ns=T0)
        w.add_attachment("rig.yaml", CONFIG_TEXT, media_type="application/yaml", log_time_ns=T0)
        for direction, t, ident, data, flags in FRAMES:
            w.frame(t, direction, ident, data, **flags)
        for i in range(300):  # enough to span several chunks
            t = T0 + 10_000 + i * 1_000_000
            w.frame(
                t, "rx", 0x100 + (i % 3), bytes([i & 0xFF, 1, 2, 3, 4, 5, 6, 7]), message="Bulk"
            )
            w.signals(
                t,
                "EngineData",
                {
                    "EngineData_Speed": 1000.0 + i,
                    "EngineData_Torque": -12.5,
                    "EngineData_Counter": i & 0xF,
                    "EngineData_Mode": "RUN" if i % 2 else "IDLE",
                    "EngineData_Temp": math.nan if i == 5 else 88.25,
                    "EngineData_CRC": 0xA5,
                },
            )
            if i % 10 == 0:
                w.node(t, "plant", {"x": i * 0.5, "saturated": i % 20 == 0, "state": "ok"})
        w.signals(T0 + 400_000_000, "Brake", {"Brake_Pressure": 12.0})
        w.stats(T0 + 500_000_000, STATS)
        w.event(T0 + 600_000_000, "e2e", "CRC mismatch", message="EngineData", counter=3)
        w.event(T0 + 700_000_000, "timeout", "Brake missing for 50 ms", message="Brake")
        counts = w.counts
    return counts


STATS = {
    "cycles": 300,
    "period_ns": {"max": 1_200_000, "mean": 1.0e6},
    "late": [0, 1, 2],
    "last_error": None,
}

EXPECTED = {
    "/can/rx": 3 + 300,
    "/can/tx": 3,
    "/rig/events": 2,
    "/signals/EngineData": 300,
    "/nodes/plant": 30,
    "/signals/Brake": 1,
    "/rig/stats": 1,
}


@pytest.fixture(scope="module")
def sample(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    counts = _write_sample(path)
    assert counts == EXPECTED
    return path


# ---------------------------------------------------------------------- plain mcap reader
@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_plain_mcap_reader_reads_everything(tmp_path: Path, compression: str) -> None:
    path = tmp_path / f"run_{compression}.mcap"
    assert _write_sample(path, compression=compression) == EXPECTED
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        stats = summary.statistics
        by_topic = {
            c.topic: stats.channel_message_counts.get(cid, 0) for cid, c in summary.channels.items()
        }
        assert by_topic == EXPECTED
        assert stats.message_count == sum(EXPECTED.values())
        assert stats.message_start_time == T0
        assert stats.message_end_time == T0 + 700_000_000
        assert len(summary.chunk_indexes) > 3
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        assert all(c.message_encoding == "json" for c in summary.channels.values())
        frame_schema = next(s for s in summary.schemas.values() if s.name == "rig.CanFrame")
        props = json.loads(frame_schema.data)["properties"]
        assert props["data"]["contentEncoding"] == "base64"

        seen: dict[str, int] = {}
        last = 0
        first_frames: list[tuple[str, int, dict[str, Any]]] = []
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            assert isinstance(message.log_time, int) and message.log_time >= last
            assert message.publish_time == message.log_time
            last = message.log_time
            obj = json.loads(message.data)
            if channel.topic.startswith("/can/") and len(first_frames) < len(FRAMES):
                first_frames.append((channel.topic, message.log_time, obj))
        assert seen == EXPECTED
        tx = first_frames[1]
        assert tx[0] == "/can/tx" and tx[1] == T0 + 1_000
        assert tx[2]["extended"] is True
        assert base64.b64decode(tx[2]["data"]) == bytes.fromhex("0102030405060708")

        attachments = {
            a.name: (a.media_type, a.data, a.log_time) for a in reader.iter_attachments()
        }
        assert attachments == {
            "vehicle.dbc": ("text/x-dbc", DBC_TEXT, T0),
            "rig.yaml": ("application/yaml", CONFIG_TEXT, T0),
        }
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert metadata == {"run": {"run_id": "r-42", "operator": "ci"}}


def _foxglove_parsable(schema: dict[str, Any], where: str) -> None:
    """The rules of Foxglove's parseJsonSchema (packages/mcap-support) for JSON channels."""
    assert schema.get("type") == "object", f"{where}: root must be an object"
    for name, field in schema["properties"].items():
        kind = field.get("type")
        path = f"{where}.{name}"
        if kind in ("boolean", "number", "integer"):
            continue
        if kind == "string":
            assert field.get("contentEncoding") in (None, "base64"), path
        elif kind == "object":
            _foxglove_parsable(field, path)
        elif kind == "array":
            item = field["items"]
            assert item.get("type") in ("boolean", "string", "number", "integer", "object"), path
            assert item.get("type") != "string" or "contentEncoding" not in item, path
            if item["type"] == "object":
                _foxglove_parsable(item, path)
        else:
            raise AssertionError(f"{path}: Foxglove cannot parse type {kind!r}")


def test_schemas_are_foxglove_parsable(sample: Path) -> None:
    with open(sample, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    names = set()
    for schema in summary.schemas.values():
        assert schema.encoding == "jsonschema"
        _foxglove_parsable(json.loads(schema.data), schema.name)
        names.add(schema.name)
    assert names == {
        "rig.CanFrame",
        "rig.Event",
        "rig.Signals.EngineData",
        "rig.Signals.Brake",
        "rig.Node.plant",
        "rig.LoopStats",
    }


# ---------------------------------------------------------------------- our reader
def test_read_info(sample: Path) -> None:
    info = read_info(sample)
    assert info.complete and info.problem is None
    assert {c.topic: c.count for c in info.channels} == EXPECTED
    assert info.message_count == sum(EXPECTED.values())
    assert info.start_ns == T0 and info.end_ns == T0 + 700_000_000
    by_topic = {c.topic: c for c in info.channels}
    assert by_topic["/can/tx"].first_ns == T0 + 1_000
    assert by_topic["/can/tx"].last_ns == T0 + 5_000
    assert by_topic["/signals/EngineData"].schema == "rig.Signals.EngineData"
    assert by_topic["/rig/stats"].first_ns == T0 + 500_000_000
    assert info.attachments == [
        ("vehicle.dbc", "text/x-dbc", len(DBC_TEXT)),
        ("rig.yaml", "application/yaml", len(CONFIG_TEXT)),
    ]
    assert info.metadata == {"run": {"run_id": "r-42", "operator": "ci"}}
    assert info.chunk_count > 3 and info.compression == ["zstd"]


def test_read_span_closed_and_cut(sample: Path, tmp_path: Path) -> None:
    """A closed log: the summary's span and counts (as read_info's). A log cut before its end:
    the span of the chunks whose headers are whole, and no count (it would take reading them)."""
    from rig.log.reader import read_span

    span = read_span(sample)
    assert (span.start_ns, span.end_ns) == (T0, T0 + 700_000_000)
    assert span.counts == EXPECTED
    data = sample.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    part = read_span(cut)
    assert part.counts is None
    assert part.start_ns == T0 and part.end_ns is not None and T0 < part.end_ns < T0 + 700_000_000
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(data[:8])  # the magic only
    assert read_span(empty) == type(span)(None, None, None)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"nope, not a log")
    with pytest.raises(LogError, match="not an MCAP file"):
        read_span(junk)


def test_iter_messages_round_trip(sample: Path) -> None:
    frames = list(iter_messages(sample, ["/can/rx", "/can/tx"]))
    assert len(frames) == EXPECTED["/can/rx"] + EXPECTED["/can/tx"]
    for (direction, t, ident, data, flags), (topic, log_time, obj) in zip(
        FRAMES, frames, strict=False
    ):
        assert topic == f"/can/{direction}"
        assert log_time == t
        assert obj["id"] == ident and obj["data"] == data
        assert obj["extended"] is bool(flags.get("is_extended"))
        assert obj["fd"] is bool(flags.get("is_fd"))
        assert obj["brs"] is bool(flags.get("bitrate_switch"))
        assert obj["error"] is bool(flags.get("is_error"))
        assert obj["remote"] is bool(flags.get("is_remote"))
        assert obj["dlc"] == flags.get("dlc", len(data))
        assert obj["bus"] == flags.get("channel", "can0")
        assert obj["message"] == flags.get("message", "")

    everything = list(iter_messages(sample))
    assert len(everything) == sum(EXPECTED.values())
    times = [t for _, t, _ in everything]
    assert times == sorted(times)
    signals = [o for topic, _, o in everything if topic == "/signals/EngineData"]
    assert signals[0] == {
        "EngineData_Speed": 1000.0,
        "EngineData_Torque": -12.5,
        "EngineData_Counter": 0,
        "EngineData_Mode": "IDLE",
        "EngineData_Temp": 88.25,
        "EngineData_CRC": 0xA5,
    }
    assert signals[5]["EngineData_Temp"] is None  # NaN is stored as null (valid JSON)
    node = next(o for topic, _, o in everything if topic == "/nodes/plant")
    assert node == {"x": 0.0, "saturated": True, "state": "ok"}
    stats = next(o for topic, _, o in everything if topic == "/rig/stats")
    assert stats == STATS
    events = [o for topic, _, o in everything if topic == "/rig/events"]
    assert events[0] == {
        "kind": "e2e",
        "text": "CRC mismatch",
        "message": "EngineData",
        "counter": 3,
    }
    assert events[1]["kind"] == "timeout"


def test_attachments_and_metadata(sample: Path) -> None:
    assert read_attachments(sample) == {"vehicle.dbc": DBC_TEXT, "rig.yaml": CONFIG_TEXT}
    assert read_metadata(sample) == {"run": {"run_id": "r-42", "operator": "ci"}}


def test_format_info_and_log_info_command(sample: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = format_info(read_info(sample))
    assert "/signals/EngineData" in text and "300" in text
    # ISO 8601 UTC to the nanosecond (1700000000.123456789 s since the epoch) ... and nanoseconds
    assert "time:      2023-11-14T22:13:20.123456789Z .. 2023-11-14T22:13:20.823456789Z  (0.700 s)" in text
    assert f"{T0} ns" in text
    # per channel: the rate over its span and its times from the log start (300 signals, 1 ms apart)
    row = next(line.split() for line in text.splitlines() if line.strip().startswith("/signals/EngineData"))
    assert row[2:] == ["300", "1000.0", "+0.000010", "..", "+0.299010"], row
    brake = next(line.split() for line in text.splitlines() if line.strip().startswith("/signals/Brake"))
    assert brake[2:4] == ["1", "-"]  # one message: no rate
    assert "vehicle.dbc" in text and "run_id = r-42" in text
    assert main(["log", "info", str(sample)]) == 0
    assert capsys.readouterr().out == text + "\n"


def test_format_info_at_the_ends_of_mcap_time() -> None:
    """MCAP times are uint64 ns: from the epoch to year 2554, all shown as dates (a damaged or
    hand-made log may hold either end)."""
    top = 2**64 - 1
    info = LogInfo("x.mcap", [ChannelInfo("/a", "s", "json", 2, 0, top)], 0, top, 2, [], {}, True)
    text = format_info(info)
    assert "time:      1970-01-01T00:00:00.000000000Z .. 2554-07-21T23:34:33.709551615Z" in text
    assert "+0.000000 .. +18446744073.709553" in text


def test_log_info_command_damaged_and_not_mcap(
    sample: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(sample.read_bytes()[:-30])
    assert main(["log", "info", str(cut)]) == 1
    captured = capsys.readouterr()
    assert "INCOMPLETE" in captured.out
    assert captured.err.startswith("rig log info: warning: ") and captured.err.count("\n") == 1
    bad = tmp_path / "notes.mcap"
    bad.write_text("hello\n")
    assert main(["log", "info", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "notes.mcap" in err and "not an MCAP file" in err
    assert main(["log", "info", str(tmp_path / "missing.mcap")]) == 2
    assert "missing.mcap" in capsys.readouterr().err


def test_reads_files_of_the_mcap_library(tmp_path: Path) -> None:
    """Channels inside chunks, messages out of order: plain MCAP from mcap.writer."""
    from mcap.writer import Writer

    path = tmp_path / "lib.mcap"
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=1024)
        w.start("x", "y")
        sid = w.register_schema("s", "jsonschema", b"{}")
        cid = w.register_channel("/a", "json", sid)
        for i in range(200):
            w.add_message(cid, 1000 - i, json.dumps({"i": i}).encode(), 0)
        w.finish()  # type: ignore[no-untyped-call]
    msgs = list(iter_messages(path))
    assert [t for _, t, _ in msgs] == list(range(801, 1001))
    info = read_info(path)
    assert info.complete and info.channels[0].count == 200
    assert (info.start_ns, info.end_ns) == (801, 1000)


# ---------------------------------------------------------------------- writer contract
def test_close_twice_and_write_after_close(tmp_path: Path) -> None:
    w = RunLogWriter(tmp_path / "a.mcap")
    w.frame(1, "rx", 1, b"\x01")
    w.close()
    w.close()
    calls: list[Callable[[], None]] = [
        lambda: w.frame(2, "rx", 1, b"\x01"),
        lambda: w.signals(2, "M", {"a": 1.0}),
        lambda: w.node(2, "n", {"a": 1.0}),
        lambda: w.stats(2, {"a": 1}),
        lambda: w.event(2, "info", "x"),
        lambda: w.add_metadata("m", {"a": "b"}),
        lambda: w.add_attachment("a", b"x"),
    ]
    for call in calls:
        with pytest.raises(LogError, match="closed"):
            call()
    assert read_info(tmp_path / "a.mcap").message_count == 1
    with RunLogWriter(tmp_path / "b.mcap") as w2:
        w2.event(5, "info", "hello")
    assert w2.closed
    assert read_info(tmp_path / "b.mcap").complete


@pytest.mark.parametrize(
    ("call", "needle"),
    [
        (lambda w: w.frame(1, "up", 1, b""), "direction"),
        (lambda w: w.frame(1, "rx", 0x800, b""), "0..0x7FF"),
        (lambda w: w.frame(1, "rx", 0x20000000, b"", is_extended=True), "0..0x1FFFFFFF"),
        (lambda w: w.frame(1, "rx", 1, bytes(9)), "at most 8"),
        (lambda w: w.frame(1, "rx", 1, bytes(10), is_fd=True), "CAN FD"),
        (lambda w: w.frame(-1, "rx", 1, b""), "log_time_ns"),
        (lambda w: w.frame(1.5, "rx", 1, b""), "log_time_ns"),
        (lambda w: w.frame(1, "rx", 1, "abc"), "bytes"),
        (lambda w: w.signals(1, "M", {"a": object()}), "signals of M"),
        (lambda w: w.signals(-5, "M", {"a": 1.0}), "log_time_ns"),
        (lambda w: w.stats(1, {"a": object()}), "stats"),
        (lambda w: w.add_metadata("m", {"a": 1}), "metadata"),
        (lambda w: w.add_attachment("a", "text"), "bytes"),
    ],
)
def test_bad_input_is_one_line_log_error(tmp_path: Path, call: Any, needle: str) -> None:
    path = tmp_path / "bad.mcap"
    with RunLogWriter(path) as w:
        with pytest.raises(LogError) as info:
            call(w)
        message = str(info.value)
        assert "\n" not in message and str(path) in message and needle in message
        w.frame(10, "rx", 1, b"\x02")  # the writer is still usable
    assert read_info(path).message_count == 1


def test_bad_writer_options(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="compression must be one of"):
        RunLogWriter(tmp_path / "a.mcap", compression="gzip")
    with pytest.raises(LogError, match="chunk_size"):
        RunLogWriter(tmp_path / "a.mcap", chunk_size=10)
    with pytest.raises(LogError, match="cannot create"):
        RunLogWriter(tmp_path / "no" / "such" / "dir.mcap")


# ---------------------------------------------------------------------- damaged files
def test_truncated_file_never_tracebacks(sample: Path, tmp_path: Path) -> None:
    data = sample.read_bytes()
    cut = tmp_path / "cut.mcap"
    total = sum(EXPECTED.values())
    step = max(1, len(data) // 60)
    for keep in [*range(0, len(data), step), len(data) - 1, len(data) - 30]:
        cut.write_bytes(data[:keep])
        try:
            info = read_info(cut)
        except LogError as exc:  # only when not even the magic is there
            assert keep < 8 and "\n" not in str(exc) and "cut.mcap" in str(exc)
            continue
        assert not info.complete
        assert info.problem is not None and "cut.mcap" in info.problem and "\n" not in info.problem
        problems: list[str] = []
        got = list(iter_messages(cut, problems=problems))
        assert len(got) == info.message_count <= total
        assert problems and all("\n" not in p for p in problems)
        with pytest.raises(LogError) as strict:
            list(iter_messages(cut))
        assert "\n" not in str(strict.value) and "cut.mcap" in str(strict.value)
    # cutting only the footer/summary loses no message
    cut.write_bytes(data[:-30])
    assert read_info(cut).message_count == total


def test_corrupt_chunk_is_skipped_and_reported(sample: Path, tmp_path: Path) -> None:
    data = bytearray(sample.read_bytes())
    with open(sample, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    victim = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)[2]
    middle = victim.chunk_start_offset + victim.chunk_length - 20
    data[middle : middle + 8] = b"\xff" * 8
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(bytes(data))
    problems: list[str] = []
    got = list(iter_messages(bad, problems=problems))
    assert 0 < len(got) < sum(EXPECTED.values())
    assert len(problems) == 1 and f"chunk at byte {victim.chunk_start_offset}" in problems[0]
    info = read_info(bad)  # every chunk is checked: the damage is found, counts are what is readable
    assert info.complete and info.problems == problems
    assert info.problem == problems[0] and info.message_count == len(got)
    quick = read_info(bad, verify=False)  # trusts the intact summary
    assert quick.problem is None and quick.message_count == sum(EXPECTED.values())
    with pytest.raises(LogError, match=r"corrupt\.mcap: chunk at byte"):
        list(iter_messages(bad))


_KILL_CHILD = textwrap.dedent(
    """
    import sys, time
    from rig.log import RunLogWriter
    w = RunLogWriter(sys.argv[1], chunk_size=2048, background=sys.argv[2] == "background")
    w.add_attachment("rig.yaml", b"rate: 1000")
    i = 0
    t0 = 1_700_000_000_000_000_000
    print("ready", flush=True)
    try:
        while True:
            w.frame(t0 + i * 1000, "rx", 0x100 + i % 7, bytes([i & 255] * 8))
            w.signals(t0 + i * 1000, "M", {"a": i * 0.5, "b": i})
            i += 1
            if i % 50 == 0:
                time.sleep(0.001)
    finally:
        w.close()
    """
)


WRITER_THREADS = pytest.mark.parametrize("mode", ["in-thread", "background"])


def _child(path: Path, mode: str) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [sys.executable, "-c", _KILL_CHILD, str(path), mode],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    deadline = time.monotonic() + 10
    while path.stat().st_size < 40_000 and time.monotonic() < deadline:
        time.sleep(0.02)
    return proc


@WRITER_THREADS
def test_sigkill_leaves_recoverable_chunks(tmp_path: Path, mode: str) -> None:
    path = tmp_path / "killed.mcap"
    proc = _child(path, mode)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    info = read_info(path)
    assert not info.complete and info.problem is not None
    assert "killed.mcap" in info.problem
    counts = {c.topic: c.count for c in info.channels}
    assert counts["/can/rx"] > 100 and counts["/signals/M"] > 100
    assert info.attachments == [("rig.yaml", "text/plain", 10)]
    problems: list[str] = []
    msgs = list(iter_messages(path, problems=problems))
    assert len(msgs) == info.message_count and problems


@WRITER_THREADS
def test_ctrl_c_closes_a_valid_file(tmp_path: Path, mode: str) -> None:
    path = tmp_path / "interrupted.mcap"
    proc = _child(path, mode)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=10)
    info = read_info(path)
    assert info.complete and info.problem is None, info.problem
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        n = sum(1 for _ in reader.iter_messages())
        summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert n == summary.statistics.message_count == info.message_count > 200
    counts = {c.topic: c.count for c in info.channels}
    assert abs(counts["/can/rx"] - counts["/signals/M"]) <= 1


# ---------------------------------------------------------------------- exports
def test_export_candump_exact(sample: Path, tmp_path: Path) -> None:
    out = tmp_path / "run.log"
    n = export_candump(sample, out)
    assert n == EXPECTED["/can/rx"] + EXPECTED["/can/tx"]
    lines = out.read_text().splitlines()
    assert lines[:6] == [
        "(1700000000.123456) can0 123#DEADBEEF",
        "(1700000000.123457) can0 1ABCDEF0#0102030405060708",
        "(1700000000.123458) can0 456##1000102030405060708090A0B",
        "(1700000000.123459) can0 20000080#0000000000000000",
        "(1700000000.123460) can0 7FF#R4",
        "(1700000000.123461) can1 001#00",
    ]
    assert lines[6] == "(1700000000.123466) can0 100#0001020304050607"
    # python-can's candump reader agrees on the frames
    back = list(can.CanutilsLogReader(out))
    assert len(back) == n
    assert back[2].is_fd and back[2].bitrate_switch and bytes(back[2].data) == bytes(range(12))
    assert back[1].is_extended_id and back[1].arbitration_id == 0x1ABCDEF0
    assert back[3].is_error_frame
    assert back[4].is_remote_frame and back[4].dlc == 4


def test_export_asc_read_back_by_python_can(sample: Path, tmp_path: Path) -> None:
    out = tmp_path / "run.asc"
    n = export_asc(sample, out)
    assert n == EXPECTED["/can/rx"] + EXPECTED["/can/tx"]
    text = out.read_text()
    assert text.startswith("date ") and "base hex  timestamps absolute" in text
    assert "\n 0.000000 1  123             Rx   d 4 DE AD BE EF\n" in text
    frames = list(iter_messages(sample, ["/can/rx", "/can/tx"]))
    back = list(can.ASCReader(out))
    assert len(back) == len(frames)
    for (topic, t, f), m in zip(frames, back, strict=True):
        assert abs(m.timestamp - (t - T0) / 1e9) < 1.5e-6
        assert m.is_error_frame is f["error"]
        if f["error"]:
            continue  # ASC keeps no error-frame payload
        assert m.arbitration_id == f["id"]
        assert m.is_extended_id is f["extended"]
        assert m.is_fd is f["fd"] and m.bitrate_switch is f["brs"]
        assert m.is_remote_frame is f["remote"]
        assert m.is_rx is (topic == "/can/rx")
        assert m.dlc == f["dlc"]
        assert bytes(m.data) == f["data"]
        assert m.channel == (1 if f["bus"] == "can1" else 0)


def test_export_csv_long(sample: Path, tmp_path: Path) -> None:
    out = tmp_path / "signals.csv"
    rows = export_csv(sample, out, messages=["EngineData"])
    assert rows == 300 * 6
    lines = out.read_text().splitlines()
    t = T0 + 10_000
    assert lines[:7] == [
        "log_time_ns,time_s,message,signal,value",
        f"{t},1700000000.123466789,EngineData,EngineData_Speed,1000.0",
        f"{t},1700000000.123466789,EngineData,EngineData_Torque,-12.5",
        f"{t},1700000000.123466789,EngineData,EngineData_Counter,0",
        f"{t},1700000000.123466789,EngineData,EngineData_Mode,IDLE",
        f"{t},1700000000.123466789,EngineData,EngineData_Temp,88.25",
        f"{t},1700000000.123466789,EngineData,EngineData_CRC,165",
    ]
    nan_row = lines[1 + 5 * 6 + 4]
    assert nan_row.endswith("EngineData,EngineData_Temp,")  # NaN -> empty cell
    assert export_csv(sample, tmp_path / "all.csv") == 300 * 6 + 1
    with pytest.raises(LogError, match="no signals of message 'Nope'"):
        export_csv(sample, tmp_path / "x.csv", messages=["Nope"])


def test_export_csv_wide(sample: Path, tmp_path: Path) -> None:
    out_dir = tmp_path / "wide"
    out_dir.mkdir()
    assert export_csv(sample, out_dir) == 301  # a directory means wide, one CSV per message
    engine = (out_dir / "EngineData.csv").read_text().splitlines()
    assert engine[0] == (
        "log_time_ns,time_s,EngineData_Speed,EngineData_Torque,EngineData_Counter,"
        "EngineData_Mode,EngineData_Temp,EngineData_CRC"
    )
    assert engine[2] == f"{T0 + 1_010_000},1700000000.124466789,1001.0,-12.5,1,RUN,88.25,165"
    assert len(engine) == 301
    assert (out_dir / "Brake.csv").read_text().splitlines()[1].endswith(",12.0")
    single = tmp_path / "wide.csv"
    assert export_csv(sample, single, wide=True) == 301
    header = single.read_text().splitlines()[0].split(",")
    assert header[:3] == ["log_time_ns", "time_s", "message"] and "Brake_Pressure" in header


def test_log_export_command(sample: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x.log"
    assert main(["log", "export", str(sample), "--format", "candump", "-o", str(out)]) == 0
    assert capsys.readouterr().out == f"wrote 306 frames (candump) to {out}\n"
    argv = ["log", "export", str(sample), "--format", "candump", "-o", str(out)]
    assert main([*argv, "--message", "EngineData"]) == 0
    assert out.read_text() == "(1700000000.123456) can0 123#DEADBEEF\n"
    with pytest.raises(SystemExit) as exit_info:
        main(["log", "export", str(sample), "--format", "pdf"])
    assert exit_info.value.code == 2 and "invalid choice: 'pdf'" in capsys.readouterr().err
    with pytest.raises(LogError, match="format must be one of csv, candump, asc, got 'pdf'"):
        export_log(sample, tmp_path / "x.pdf", "pdf")
    assert main(["log", "export", str(sample), "--format", "csv", "-o", str(sample)]) == 2
    err = capsys.readouterr().err
    assert err == f"rig: error: {sample}: output would overwrite the log\n"
    assert sample.stat().st_size > 0  # untouched
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(sample.read_bytes()[: sample.stat().st_size // 2])
    assert main(["log", "export", str(cut), "-o", str(tmp_path / "cut.csv")]) == 1
    captured = capsys.readouterr()
    assert "wrote" in captured.out and "warning" in captured.err and "cut.mcap" in captured.err
    # "-" writes to stdout and reports on stderr
    assert main(["log", "export", str(sample), "--format", "candump", "-o", "-", "--message", "Bulk"]) == 0
    captured = capsys.readouterr()
    assert len(captured.out.splitlines()) == 300 and "#" in captured.out
    assert captured.err == "wrote 300 frames (candump) to stdout\n"
    # the default output sits next to the log
    assert main(["log", "export", str(sample), "--format", "asc"]) == 0
    assert sample.with_suffix(".asc").exists()
    assert capsys.readouterr().out == (f"wrote 306 frames (asc) to {sample.with_suffix('.asc')}\n"
                                       "channel 1 = can0, channel 2 = can1\n")
    sample.with_suffix(".asc").unlink()


# ---------------------------------------------------------------------- hot paths and memory
# (issue 13: McapSink.frame/signals are the loop's per-frame cost; bench/bench_log.py times them)
T_GOLD = 1_700_000_000_000_000_000
#: sha256 of the golden log as the writer before issue 13 wrote it (compression none, library
#: version "0"): the faster writer must write the same bytes for the same calls
GOLDEN_SHA256 = "9c2915c6d5479f40dcbadcb8f2b3bd92cb87be9b06b60a26b553cd0812f8dd4c"


def _golden_calls(w: RunLogWriter, frame: Callable[..., None]) -> None:
    """Every kind of frame, and signals whose layout breaks (NaN, inf, a bool, a str, an extra
    and a missing key) between samples of one layout; nodes with bools; events, stats."""
    import random

    rnd = random.Random(13)
    w.add_metadata("run", {"name": "golden"})
    w.add_attachment("a.dbc", b'VERSION ""\n', media_type="application/x-dbc", log_time_ns=5)
    for i in range(1500):
        t = T_GOLD + i * 100_000
        kind = rnd.random()
        ident = rnd.choice([0x100, 0x101, 0x7FF, 0x18FF50E5])
        ext = ident > 0x7FF
        if kind < 0.05:
            m = can.Message(arbitration_id=ident, data=bytes(range(12)), is_fd=True,
                            is_extended_id=ext, bitrate_switch=rnd.random() < 0.5,
                            error_state_indicator=rnd.random() < 0.5)
        elif kind < 0.08:
            m = can.Message(arbitration_id=ident & 0x7FF, is_remote_frame=True,
                            dlc=rnd.randint(0, 8), is_extended_id=False)
        elif kind < 0.1:
            m = can.Message(arbitration_id=0x80, data=bytes(8), is_error_frame=True,
                            is_extended_id=False)
        else:
            m = can.Message(arbitration_id=ident, data=rnd.randbytes(rnd.choice([0, 1, 8, 8])),
                            is_extended_id=ext)
        frame(w, t, rnd.choice(["rx", "tx"]), m, rnd.choice(["ecu", "plant"]),
              rnd.choice(["", "M1", "M2"]))
        v: dict[str, Any] = {"M_CRC": i & 255, "M_Counter": i & 15, "M_Speed": rnd.random() * 1000,
                             "M_T": -rnd.random()}
        if i % 97 == 0:
            v["M_T"] = math.nan
        if i % 89 == 0:
            v["M_T"] = -math.inf
        if i % 83 == 0:
            v["M_Speed"] = True
        if i % 71 == 0:
            v["extra"] = 1
        if i % 67 == 0:
            del v["M_CRC"]
        if i % 61 == 0:
            v["M_CRC"] = "SNA"
        w.signals(t, f"M{i % 3}", v)
        if i % 10 == 0:
            w.node(t, "n", {"x": i * 0.5, "ok": i % 20 == 0})
        if i % 500 == 0:
            w.event(t, "info", "hello", k=i)
            w.stats(t, {"cycles": i, "x": [1, 2.5]})


def _by_fields(w: RunLogWriter, t: int, d: str, m: can.Message, ch: str, name: str) -> None:
    w.frame(t, d, m.arbitration_id, m.data, is_extended=m.is_extended_id, is_fd=m.is_fd,
            is_error=m.is_error_frame, is_remote=m.is_remote_frame,
            bitrate_switch=m.bitrate_switch, error_state_indicator=m.error_state_indicator,
            channel=ch, message=name, dlc=m.dlc if m.is_remote_frame else None)


def _by_message(w: RunLogWriter, t: int, d: str, m: can.Message, ch: str, name: str) -> None:
    w.frame_message(t, d, m, ch, name)


@pytest.mark.parametrize("background", [False, True], ids=["in-thread", "background"])
@pytest.mark.parametrize("frame", [_by_fields, _by_message], ids=["frame", "frame_message"])
def test_writer_output_is_byte_identical_to_before(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, frame: Callable[..., None], background: bool
) -> None:
    """Old logs and new logs are the same format: the same calls give the same bytes (and the
    background writer thread writes the file the calling thread would)."""
    import hashlib

    import rig

    monkeypatch.setattr(rig, "__version__", "0")
    path = tmp_path / "golden.mcap"
    with RunLogWriter(path, chunk_size=2048, compression="none", background=background) as w:
        _golden_calls(w, frame)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == GOLDEN_SHA256
    assert read_info(path).complete


def test_mcap_sink_frame_is_the_writer_frame_message(tmp_path: Path) -> None:
    from rig.sinks import McapSink

    path = tmp_path / "sink.mcap"
    frames = [
        can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False),
        can.Message(arbitration_id=0x18FF50E5, data=bytes(8), is_extended_id=True),
        can.Message(arbitration_id=0x7FF, is_remote_frame=True, dlc=3, is_extended_id=False),
        can.Message(arbitration_id=0x10, data=bytes(range(16)), is_fd=True, bitrate_switch=True,
                    is_extended_id=False),
    ]
    with McapSink(path) as sink:
        assert sink.frame == sink.writer.frame_message  # the loop calls the writer directly
        for i, f in enumerate(frames * 3):
            sink.frame(T0 + i, "tx" if i % 2 else "rx", f, "ecu", "M" if i % 3 else "")
    got = [(topic, t, obj) for topic, t, obj in iter_messages(path)]
    assert len(got) == 12
    for i, (topic, t, obj) in enumerate(got):
        f = frames[i % 4]
        assert (topic, t) == ("/can/tx" if i % 2 else "/can/rx", T0 + i)
        assert (obj["id"], obj["data"], obj["extended"], obj["remote"], obj["fd"], obj["brs"]) == (
            f.arbitration_id, bytes(f.data), f.is_extended_id, f.is_remote_frame, f.is_fd,
            f.bitrate_switch,
        )
        assert obj["dlc"] == f.dlc and obj["bus"] == "ecu" and obj["message"] == ("M" if i % 3 else "")


@pytest.mark.parametrize(
    ("frame", "needle"),
    [
        ("not a frame", "can.Message"),
        (can.Message(arbitration_id=0x800, data=b"", is_extended_id=False), "0..0x7FF"),
        (can.Message(arbitration_id=1, data=bytes(8), is_extended_id=False), "direction"),
    ],
)
def test_frame_message_bad_input_is_one_line_log_error(
    tmp_path: Path, frame: Any, needle: str
) -> None:
    path = tmp_path / "bad.mcap"
    with RunLogWriter(path) as w:
        w.frame_message(1, "rx", can.Message(arbitration_id=1, data=bytes(8), is_extended_id=False))
        with pytest.raises(LogError) as info:
            w.frame_message(2, "up" if needle == "direction" else "rx", frame)
        assert "\n" not in str(info.value) and str(path) in str(info.value) and needle in str(info.value)
        odd = can.Message(arbitration_id=1, data=bytes(8), is_extended_id=False)
        odd.data = "12345678"  # type: ignore[assignment]  # same length, not bytes: not from the cache
        with pytest.raises(LogError, match="bytes"):
            w.frame_message(3, "rx", odd)
    assert read_info(path).message_count == 1
    with pytest.raises(LogError, match="closed"):
        w.frame_message(4, "rx", can.Message(arbitration_id=1, data=bytes(8), is_extended_id=False))


def test_frame_layout_cache_is_bounded(tmp_path: Path) -> None:
    """Frames from outside: a flood of distinct ids must not grow the writer's memory."""
    from rig.log.writer import FRAME_CACHE_SIZE

    with RunLogWriter(tmp_path / "flood.mcap", chunk_size=1 << 20) as w:
        for ident in range(FRAME_CACHE_SIZE + 500):
            w.frame_message(T0 + ident, "rx", can.Message(arbitration_id=ident, data=b"\x00",
                                                          is_extended_id=True))
            assert len(w._frame_cache) <= FRAME_CACHE_SIZE and len(w._classic_cache) <= FRAME_CACHE_SIZE
    assert read_info(tmp_path / "flood.mcap").message_count == FRAME_CACHE_SIZE + 500


def test_signals_fast_path_keeps_the_values(tmp_path: Path) -> None:
    """After the numeric layout is set: other key orders, numpy scalars, bools, non-finite
    floats, strings, extra and missing keys are written as the values say (no fast-path text)."""
    import numpy as np

    path = tmp_path / "values.mcap"
    base = {"a": 1, "b": 2.5, "c": -3}
    samples: list[dict[str, Any]] = [
        base,
        {"c": -4, "a": 2, "b": 0.1},  # reordered
        {"a": np.int64(7), "b": np.float64(1.25), "c": np.float32(0.5)},
        {"a": True, "b": 2.5, "c": False},
        {"a": 1, "b": math.nan, "c": math.inf},
        {"a": 1, "b": "ON", "c": -3},
        {"a": 1, "b": 2.5, "c": -3, "d": 9},
        {"a": 1, "b": 2.5},
        {"a": 10**30, "b": 1e300, "c": -0.0},
        base,
    ]
    expected: list[dict[str, Any]] = [
        base,
        {"c": -4, "a": 2, "b": 0.1},
        {"a": 7, "b": 1.25, "c": 0.5},
        {"a": True, "b": 2.5, "c": False},
        {"a": 1, "b": None, "c": None},
        {"a": 1, "b": "ON", "c": -3},
        {"a": 1, "b": 2.5, "c": -3, "d": 9},
        {"a": 1, "b": 2.5},
        {"a": 10**30, "b": 1e300, "c": -0.0},
        base,
    ]
    with RunLogWriter(path) as w:
        for i, values in enumerate(samples):
            w.signals(T0 + i, "M", values)
    got = [obj for _, _, obj in iter_messages(path, ["/signals/M"])]
    assert got == expected
    for g, e in zip(got, expected, strict=True):
        assert {k: type(v) for k, v in g.items()} == {k: type(v) for k, v in e.items()}
    assert list(got[1]) == ["a", "b", "c"]  # keys in the channel's first order
    assert math.copysign(1.0, got[8]["c"]) < 0


def _index_growth(path: Path, chunks: int) -> int:
    """Bytes of Python memory the writer gained over ``chunks`` more 1 KiB chunks."""
    import tracemalloc

    w = RunLogWriter(path, chunk_size=1024)

    def run(n: int, start: int) -> None:
        for i in range(start, start + n):
            t = T0 + i * 1_000_000
            w.frame(t, "rx", 0x100 + i % 8, bytes(8), channel="ecu", message=f"M{i % 8}")
            w.signals(t, f"M{i % 8}", {"M_CRC": i & 255, "M_Speed": i * 0.25, "M_T": -1.5})

    run(2000, 0)  # warm up: every channel, layout and cache exists
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        per_chunk = 2000 // max(w.chunk_count, 1)
        run(chunks * per_chunk, 2000)
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    w.close()
    return grown


def test_chunk_indexes_stay_in_bounded_memory(tmp_path: Path) -> None:
    """The summary's chunk indexes are the writer's only per-chunk state: memory stays flat
    over thousands of chunks (before: 1.3-2.6 KB of Python objects kept per chunk, ~250 MB an
    hour at 1 kHz with ~10 frames and their signals a cycle; see rig.log.writer._IndexStore)."""
    from rig.log.writer import INDEX_MEMORY

    path = tmp_path / "long.mcap"
    grown = _index_growth(path, 3000)
    assert grown < INDEX_MEMORY + 256 * 1024, grown
    info = read_info(path)
    assert info.complete and info.chunk_count > 3000
    assert sorted(os.listdir(tmp_path)) == ["long.mcap"]  # the temporary index file is gone
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and len(summary.chunk_indexes) == info.chunk_count
        assert sum(1 for _ in reader.iter_messages()) == info.message_count


def test_spilled_chunk_indexes_write_the_same_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Chunk indexes kept in memory, spilled to the temporary file early, or kept in memory
    because that file cannot be made: three identical files."""
    from rig.log import writer as writer_module

    def write(path: Path) -> tuple[bytes, int]:
        held = 0
        with RunLogWriter(path, chunk_size=1024) as w:
            for i in range(3000):
                w.frame(T0 + i, "rx", 0x100 + i % 5, bytes([i & 255]) * 8, message=f"M{i % 5}")
                w.signals(T0 + i, f"M{i % 5}", {"x": i * 0.5, "n": i})
                held = max(held, w.index_bytes_in_memory)
            chunks = w.chunk_count
        assert chunks > 400
        return path.read_bytes(), held

    in_memory, held = write(tmp_path / "memory.mcap")
    assert held > 300 + 1024  # all of them (~90 bytes a chunk)
    monkeypatch.setattr(writer_module, "INDEX_MEMORY", 300)
    spilled, held = write(tmp_path / "spilled.mcap")
    assert held < 300 + 1024  # at most INDEX_MEMORY and one chunk's record before a spill

    def no_temporary_file(directory: Path) -> int:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(writer_module, "_temporary_fd", no_temporary_file)
    fallback, held = write(tmp_path / "fallback.mcap")
    assert in_memory == spilled == fallback
    assert sorted(os.listdir(tmp_path)) == ["fallback.mcap", "memory.mcap", "spilled.mcap"]
