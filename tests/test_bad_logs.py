"""Bad-input corpus of run logs, generated from one good small log (no binary blobs).

Every broken log goes through ``rig log info``, ``rig log export`` (csv and candump) and
``iter_frames``: none may raise a traceback, the exit codes are the documented ones
(0 intact, 1 damaged or not closed, 2 not an MCAP file), every problem is one line, and
every frame of an intact chunk is read.
"""

from __future__ import annotations

import random
import struct
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from rig.cli import main
from rig.errors import LogError
from rig.log import RunLogWriter, iter_frames, read_info
from rig.log.reader import MAX_PROBLEMS

T0 = 1_000_000_000  # small enough for can.Message float timestamps to round back exactly
N_FRAMES = 160
MAGIC = b"\x89MCAP0\r\n"
# Chunk record body: start u64, end u64, uncompressed_size u64, crc u32, compression str, ...
PREFIX = 9
USIZE_AT = PREFIX + 16
CRC_AT = PREFIX + 24


@dataclass(frozen=True)
class Frame:
    log_time_ns: int
    arbitration_id: int
    data: bytes
    is_rx: bool


@dataclass(frozen=True)
class ChunkSpan:
    offset: int
    length: int
    start_ns: int
    end_ns: int
    compression: str


@dataclass(frozen=True)
class Good:
    path: Path
    data: bytes
    frames: list[Frame]
    chunks: list[ChunkSpan]


@dataclass(frozen=True)
class Case:
    """A broken log: its bytes, the frames that must be read, the exit codes."""

    name: str
    data: bytes
    frames: list[Frame]
    info_rc: int  # rig log info
    export_rc: int  # rig log export (csv, candump)
    needle: str = ""  # text the problem lines must contain


def _write_good(path: Path) -> list[Frame]:
    frames: list[Frame] = []
    with RunLogWriter(path, chunk_size=1024) as w:
        w.add_attachment("rig.yaml", b"rate_hz: 1000\n", media_type="application/yaml")
        w.add_metadata("run", {"name": "bad-logs"})
        for i in range(N_FRAMES):
            t = T0 + i * 1_000_000  # frame times are unique: each is in exactly one chunk
            frame = Frame(t, 0x100 + i % 7, bytes([i & 0xFF, i >> 8, 1, 2, 3, 4, 5, 6]), i % 3 != 0)
            w.frame(t, "rx" if frame.is_rx else "tx", frame.arbitration_id, frame.data, message="M")
            frames.append(frame)
            w.signals(t + 1, "M", {"M_a": i * 0.5, "M_b": i})
        w.event(T0 + N_FRAMES * 1_000_000, "info", "done")
    return frames


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> Good:
    path = tmp_path_factory.mktemp("good") / "good.mcap"
    frames = _write_good(path)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunks = sorted(
        (
            ChunkSpan(
                c.chunk_start_offset, c.chunk_length, c.message_start_time, c.message_end_time,
                c.compression,
            )
            for c in summary.chunk_indexes
        ),
        key=lambda c: c.offset,
    )
    assert len(chunks) >= 8
    return Good(path, path.read_bytes(), frames, chunks)


def _in(frames: list[Frame], keep: Callable[[int], bool]) -> list[Frame]:
    return [f for f in frames if keep(f.log_time_ns)]


def _in_chunks(good: Good, chunks: list[ChunkSpan]) -> list[Frame]:
    return _in(good.frames, lambda t: any(c.start_ns <= t <= c.end_ns for c in chunks))


def _patched(data: bytes, at: int, new: bytes) -> bytes:
    out = bytearray(data)
    out[at : at + len(new)] = new
    return bytes(out)


def _unchunked_copy(good: Good) -> bytes:
    """The good log rewritten by the mcap library without chunks (a valid, closed MCAP)."""
    out = good.path.with_name("unchunked.mcap")
    with open(good.path, "rb") as src, open(out, "wb") as dst:
        reader = make_reader(src)
        w = Writer(dst, use_chunking=False)
        w.start("rig", "test")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema is not None
            if schema.id not in schema_ids:
                schema_ids[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channel_ids:
                channel_ids[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schema_ids[schema.id], channel.metadata
                )
            w.add_message(
                channel_ids[channel.id], message.log_time, message.data, message.publish_time
            )
        w.finish()  # type: ignore[no-untyped-call]
    return out.read_bytes()


def _cases(good: Good) -> list[Case]:
    data, chunks = good.data, good.chunks
    victim = chunks[len(chunks) // 2]
    others = [c for c in chunks if c is not victim]
    all_but_victim = _in_chunks(good, others)
    cases: list[Case] = [
        Case("intact", data, good.frames, 0, 0),
        Case("empty", b"", [], 2, 2, "not an MCAP file"),
        Case("magic-only", MAGIC, [], 1, 1, "no footer"),
        Case("random", random.Random(1).randbytes(5000), [], 2, 2, "not an MCAP file"),
        Case("magic-random", MAGIC + random.Random(2).randbytes(5000), [], 1, 1, "byte 8"),
        Case("unchunked", _unchunked_copy(good), good.frames, 0, 0),
        Case(
            "chunk-crc",
            _patched(data, victim.offset + CRC_AT, bytes([data[victim.offset + CRC_AT] ^ 0xFF])),
            all_but_victim, 1, 1, "CRC mismatch",
        ),
    ]
    # the records of the chunk replaced by garbage of the same length
    head = CRC_AT + 4 + 4 + len(victim.compression) + 8
    garbage = random.Random(3).randbytes(victim.length - head)
    cases.append(
        Case("chunk-garbage", _patched(data, victim.offset + head, garbage), all_but_victim, 1, 1,
             f"chunk at byte {victim.offset}")
    )
    huge = struct.pack("<Q", 1 << 62)
    cases.append(
        Case("chunk-huge-usize", _patched(data, victim.offset + USIZE_AT, huge), all_but_victim,
             1, 1, "uncompressed size")
    )
    # a Chunk record declaring a huge length: read around through the summary ...
    cases.append(
        Case("chunk-huge-length", _patched(data, victim.offset + 1, huge), all_but_victim, 1, 1,
             f"chunk at byte {victim.offset}")
    )
    # ... and, without a footer, a scan that must stop there
    cut = _patched(data, victim.offset + 1, huge)[: chunks[-1].offset + chunks[-1].length]
    before = _in_chunks(good, [c for c in chunks if c.offset < victim.offset])
    cases.append(Case("cut-huge-length", cut, before, 1, 1, f"byte {victim.offset}"))
    # a huge Header record length: reported; the rest is read through the summary ...
    cases.append(Case("huge-header", _patched(data, 9, huge), good.frames, 1, 0, "Header record"))
    # ... but without a footer nothing can be trusted
    cases.append(Case("cut-huge-header", _patched(data, 9, huge)[:-100], [], 1, 1, "byte 8"))
    # truncated at many offsets: every chunk that is whole is read
    offsets = set(range(0, len(data), max(1, len(data) // 70)))
    for c in chunks:
        offsets |= {c.offset, c.offset + 1, c.offset + c.length - 1, c.offset + c.length}
    offsets |= {len(data) - 1, len(data) - 30, *range(9)}
    for keep in sorted(o for o in offsets if o < len(data)):
        whole = [c for c in chunks if c.offset + c.length <= keep]
        rc = 2 if keep < len(MAGIC) else 1
        cases.append(Case(f"cut-{keep}", data[:keep], _in_chunks(good, whole), rc, rc))
    return cases


def _check_lines(err: str, path: Path, rc: int, needle: str) -> None:
    lines = err.splitlines()
    assert "Traceback" not in err
    if rc == 0:
        assert lines == []
        return
    assert lines, "a problem must be reported"
    if rc == 2:
        assert len(lines) == 1 and str(path) in lines[0]
    else:
        assert len(lines) <= MAX_PROBLEMS + 1 and all("warning:" in line for line in lines)
        assert all(str(path) in line for line in lines if "... and " not in line)
    if needle:
        assert needle in err


def _frames_of(path: Path) -> tuple[list[Frame], list[str]]:
    problems: list[str] = []
    got = [
        Frame(round(m.timestamp * 1e9), m.arbitration_id, bytes(m.data), m.is_rx)
        for m in iter_frames(path, problems=problems)
    ]
    return got, problems


def test_bad_log_corpus(good: Good, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = _cases(good)
    assert len(cases) > 80
    for case in cases:
        path = tmp_path / f"{case.name}.mcap"
        path.write_bytes(case.data)
        # rig log info
        rc = main(["log", "info", str(path)])
        out, err = capsys.readouterr()
        assert rc == case.info_rc, (case.name, err)
        _check_lines(err, path, rc, case.needle)
        if rc != 2:
            assert f"{path}" in out
        # rig log export, csv and candump
        for fmt in ("csv", "candump"):
            target = tmp_path / f"{case.name}.{fmt}"
            rc = main(["log", "export", str(path), "--format", fmt, "-o", str(target)])
            _, err = capsys.readouterr()
            assert rc == case.export_rc, (case.name, fmt, err)
            _check_lines(err, path, rc, "")
            if fmt == "candump" and rc != 2:
                assert len(target.read_text().splitlines()) == len(case.frames), case.name
        # iter_frames: the intact frames, in order, problems one line each
        if case.info_rc == 2:
            with pytest.raises(LogError) as raised:
                iter_frames(path)
            assert "\n" not in str(raised.value) and str(path) in str(raised.value)
            continue
        got, problems = _frames_of(path)
        assert got == case.frames, case.name
        assert all("\n" not in p for p in problems)
        assert bool(problems) == (case.info_rc == 1 and case.export_rc == 1), case.name
        if problems:  # strict mode: one LogError after the intact frames
            with pytest.raises(LogError) as strict:
                list(iter_frames(path))
            assert "\n" not in str(strict.value), case.name


def test_flipped_bytes_never_traceback(
    good: Good, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Random single-byte damage anywhere: read as far as it goes, never a traceback."""
    rng = random.Random(10)
    path = tmp_path / "flipped.mcap"
    for _ in range(150):
        at = rng.randrange(len(MAGIC), len(good.data))
        path.write_bytes(_patched(good.data, at, bytes([good.data[at] ^ (1 << rng.randrange(8))])))
        rc = main(["log", "info", str(path)])
        err = capsys.readouterr().err
        assert rc in (0, 1) and "Traceback" not in err, (at, err)
        got, problems = _frames_of(path)
        assert all("\n" not in p for p in problems)
        assert len(got) <= len(good.frames)


def test_unchunked_log_is_complete(good: Good, tmp_path: Path) -> None:
    path = tmp_path / "unchunked.mcap"
    path.write_bytes(_unchunked_copy(good))
    info = read_info(path)
    assert info.complete and info.problems == [] and info.problem is None
    assert info.chunk_count == 0
    assert next(c for c in info.channels if c.topic == "/can/rx").count == sum(
        f.is_rx for f in good.frames
    )


def test_attachment_crc_is_checked(good: Good, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    at = good.data.index(b"rate_hz: 1000\n")
    path = tmp_path / "attachment.mcap"
    path.write_bytes(_patched(good.data, at, b"R"))
    assert main(["log", "info", str(path)]) == 1
    err = capsys.readouterr().err
    assert "attachment 'rig.yaml'" in err and "CRC mismatch" in err and err.count("\n") == 1
    assert _frames_of(path) == (good.frames, [])  # frames are not affected


def _undecodable(good: Good, n_bad: int) -> bytes:
    """The good log with ``n_bad`` frames whose JSON no longer parses, CRCs recomputed."""
    with open(good.path, "rb") as src, open(good.path.with_name("json.mcap"), "wb") as dst:
        reader = make_reader(src)
        w = Writer(dst, use_chunking=False)
        w.start("rig", "test")
        ids: dict[int, int] = {}
        bad = 0
        for schema, channel, message in reader.iter_messages():
            assert schema is not None
            if channel.id not in ids:
                sid = w.register_schema(schema.name, schema.encoding, schema.data)
                ids[channel.id] = w.register_channel(channel.topic, "json", sid)
            payload = message.data
            if channel.topic == "/can/rx" and bad < n_bad:
                payload, bad = b"{not json", bad + 1
            w.add_message(ids[channel.id], message.log_time, payload, message.publish_time)
        w.finish()  # type: ignore[no-untyped-call]
    return good.path.with_name("json.mcap").read_bytes()


def test_many_bad_messages_are_capped(good: Good, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "json.mcap"
    path.write_bytes(_undecodable(good, 40))
    for fmt in ("candump", "csv"):
        rc = main(["log", "export", str(path), "--format", fmt, "-o", str(tmp_path / "x.out")])
        lines = capsys.readouterr().err.splitlines()
        if fmt == "csv":  # the bad frames are not on the signal channels
            assert (rc, lines) == (0, [])
            continue
        assert rc == 1 and len(lines) == MAX_PROBLEMS + 1, lines
        assert lines[-1].endswith(f"... and {40 - MAX_PROBLEMS} more problem(s)")
        assert all("undecodable message" in line for line in lines[:-1])
    got, problems = _frames_of(path)
    assert len(got) == len(good.frames) - 40
    assert len(problems) == MAX_PROBLEMS + 1 and problems[-1].endswith("30 more problem(s)")


@pytest.mark.parametrize("name", ["empty", "random", "chunk-crc", "cut-huge-length"])
def test_cli_in_a_process_never_tracebacks(good: Good, tmp_path: Path, name: str) -> None:
    case = next(c for c in _cases(good) if c.name == name)
    path = tmp_path / f"{name}.mcap"
    path.write_bytes(case.data)
    done = subprocess.run(
        [sys.executable, "-m", "rig", "log", "info", str(path)],
        capture_output=True, text=True, timeout=60, check=False,
    )
    assert done.returncode == case.info_rc
    assert "Traceback" not in done.stderr and len(done.stderr.splitlines()) == 1
