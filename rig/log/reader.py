"""Read rig run logs (MCAP) - including ones that were never closed.

A closed log has a summary (schemas, channels, statistics, chunk/attachment/metadata
indexes) and a footer; it is read through those indexes. A log whose writer was killed
(SIGKILL, power loss) or that was cut short has neither: the data section is then
scanned record by record and every complete chunk is recovered; the file is reported
``complete=False`` together with a one-line ``problem`` naming the file, the byte offset
and what is wrong. Nothing here lets a bare traceback escape for a bad file: it is a
:class:`~rig.errors.LogError` (not an MCAP file, unreadable) or a recorded problem.

The records are parsed with :mod:`rig.log.records` (the MCAP v0 layout), not with
``mcap.reader``, because that reader stops with an exception at the first damaged
record instead of returning what precedes it. Plain MCAP files from other writers
(channels inside chunks, messages outside chunks, no indexes) are read as well; only
the ``json`` message encoding is decoded.

Problems while iterating messages (a chunk with a bad CRC, an unreadable tail, ...)
either raise one :class:`~rig.errors.LogError` after everything readable was yielded
(``problems=None``, the default) or are appended as one-line strings to the list passed
as ``problems``. One read reports at most :data:`MAX_PROBLEMS` distinct problems; the
rest are counted in a last ``"<file>: ... and N more problem(s)"`` line
(:func:`cap_problems` caps a list gathered from several reads the same way).

A log is *complete* when its footer is intact (it was closed): with a summary it is read
through the indexes, without chunk indexes (an unchunked MCAP) or without a summary by
scanning. :func:`read_info` also checks every chunk's CRC and every attachment's CRC,
so a damaged record in a complete log is reported, not only a missing end.

Public functions: :func:`read_info` / :func:`format_info` (what ``rig log info`` shows),
:func:`iter_messages` (decoded JSON of any channel), :func:`iter_logged_frames` and
:func:`iter_frames` (the CAN frames as :class:`LoggedFrame` / ``can.Message``),
:func:`read_channels` (channel and schema definitions), :func:`read_attachments`,
:func:`read_metadata`.
"""

from __future__ import annotations

import binascii
import bisect
import contextlib
import json
import os
import re
import struct
import sys
import zlib
from array import array
from collections.abc import Generator, Iterable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from operator import itemgetter
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Final

from rig.errors import LogError
from rig.log.records import (
    FOOTER_SIZE,
    MAGIC,
    MESSAGE_HEAD,
    MESSAGE_HEAD_SIZE,
    MESSAGE_INDEX_PREFIX,
    OP_ATTACHMENT,
    OP_ATTACHMENT_INDEX,
    OP_CHANNEL,
    OP_CHUNK,
    OP_CHUNK_INDEX,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    PREFIX,
    PREFIX_SIZE,
    AttachmentIndex,
    Channel,
    Cursor,
    Metadata,
    MetadataIndex,
    Schema,
    Short,
    Statistics,
    op_name,
    read_attachment,
    read_attachment_head,
    read_attachment_index,
    read_channel,
    read_chunk_head,
    read_chunk_index,
    read_footer,
    read_header,
    read_metadata_index,
    read_schema,
    read_statistics,
    summary_crc,
)
from rig.log.records import read_metadata as read_metadata_record
from rig.log.schemas import SCHEMA_FRAME, TOPIC_RX, TOPIC_TX

if TYPE_CHECKING:
    import can

_LOOSE_GROUP: Final = 4096
#: distinct problems one read reports; the rest are counted in one last line
MAX_PROBLEMS: Final = 10
#: largest uncompressed chunk the reader accepts (the rig writes at most 64 MiB + one message)
MAX_CHUNK_UNCOMPRESSED: Final = 1 << 30
_BIG_ENDIAN: Final = sys.byteorder == "big"
_MORE: Final = re.compile(r"\.\.\. and (\d+) more problem\(s\)$")

PathLike = str | Path
#: where problems of a damaged log go: None = raise one LogError at the end, a list = append
Problems = list[str] | None


# ---------------------------------------------------------------------- public records
@dataclass
class ChannelInfo:
    """One channel of a log: topic, schema name, message encoding, count and time range."""

    topic: str
    schema: str
    encoding: str
    count: int
    first_ns: int | None
    last_ns: int | None


@dataclass
class LogInfo:
    """What ``rig log info`` shows. ``complete`` is True when the summary was read.

    ``problems`` holds one line per problem found (not closed, cut, bad CRC...; at most
    :data:`MAX_PROBLEMS`, then a line counting the rest); ``problem`` is the first of
    them with the number of others, or None for an intact log.
    """

    path: str
    channels: list[ChannelInfo]
    start_ns: int | None
    end_ns: int | None
    message_count: int
    attachments: list[tuple[str, str, int]]
    metadata: dict[str, dict[str, str]]
    complete: bool
    problem: str | None = None
    profile: str = ""
    library: str = ""
    size: int = 0
    chunk_count: int = 0
    compression: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class ChannelSchema:
    """A channel's definition: topic, message encoding, metadata and its schema record.

    ``schema`` is the raw schema data (for the rig's ``jsonschema`` channels: UTF-8 JSON
    text); ``schema_name``/``schema_encoding``/``schema`` are empty when the channel has
    no schema (schema id 0) or its schema record was not found.
    """

    topic: str
    message_encoding: str
    metadata: dict[str, str]
    schema_name: str
    schema_encoding: str
    schema: bytes


@dataclass(frozen=True, slots=True)
class LoggedFrame:
    """One CAN frame of ``/can/rx`` or ``/can/tx`` as the rig logged it (``rig.CanFrame``).

    ``dlc`` is the data length in bytes (the requested length for a remote frame),
    ``channel`` the stored bus name (the rig stores the role's bus name there) and
    ``message`` the DBC message name, "" when unknown.
    """

    log_time_ns: int
    direction: str  # "rx" or "tx"
    channel: str
    arbitration_id: int
    is_extended_id: bool
    is_fd: bool
    is_error_frame: bool
    is_remote_frame: bool
    bitrate_switch: bool
    error_state_indicator: bool
    dlc: int
    data: bytes
    message: str

    def to_can_message(self) -> can.Message:
        """The frame as a :class:`can.Message`: timestamp = log time in seconds (float),
        ``is_rx`` False for ``/can/tx``, ``channel`` None when none was stored."""
        import can

        return can.Message(
            timestamp=self.log_time_ns / 1e9,
            arbitration_id=self.arbitration_id,
            is_extended_id=self.is_extended_id,
            is_remote_frame=self.is_remote_frame,
            is_error_frame=self.is_error_frame,
            channel=self.channel or None,
            dlc=self.dlc,
            data=self.data,
            is_fd=self.is_fd,
            is_rx=self.direction == "rx",
            bitrate_switch=self.bitrate_switch,
            error_state_indicator=self.error_state_indicator,
            check=False,
        )


# ---------------------------------------------------------------------- catalog records
@dataclass
class _ChunkRef:
    offset: int  # first byte of the record (opcode); for loose groups the first message
    length: int  # whole record incl. the 9-byte prefix
    start: int
    end: int
    compression: str = ""
    index_offsets: dict[int, int] = field(default_factory=dict)  # channel id -> MessageIndex
    loose: list[tuple[int, int]] | None = None  # (offset, record length) of loose messages


@dataclass
class _Catalog:
    path: str
    size: int
    complete: bool = False
    problem: str | None = None
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunks: list[_ChunkRef] = field(default_factory=list)
    attachments: list[AttachmentIndex] = field(default_factory=list)
    metadata_refs: list[MetadataIndex] = field(default_factory=list)
    metadata: list[Metadata] | None = None  # filled by a scan
    stats: Statistics | None = None
    header_problem: str | None = None  # the Header record is damaged (the rest may be fine)


def _read_at(f: IO[bytes], offset: int, n: int) -> bytes:
    f.seek(offset)
    return f.read(n)


def _open(path: PathLike) -> tuple[IO[bytes], int]:
    name = str(path)
    try:
        f = open(path, "rb")  # noqa: SIM115 - returned to the caller
    except OSError as exc:
        raise LogError(f"{name}: cannot open log: {exc.strerror or exc}") from None
    try:
        size = os.fstat(f.fileno()).st_size
        head = f.read(len(MAGIC))
    except OSError as exc:
        f.close()
        raise LogError(f"{name}: cannot read log: {exc.strerror or exc}") from None
    if head != MAGIC:
        f.close()
        what = "empty file" if size == 0 else f"first bytes {head[:8]!r}"
        raise LogError(f"{name}: not an MCAP file (expected magic {MAGIC!r}, got {what})")
    return f, size


# ---------------------------------------------------------------------- catalog
def _catalog(path: PathLike, f: IO[bytes], size: int) -> _Catalog:
    try:
        return _build_catalog(path, f, size)
    except OSError as exc:
        raise LogError(f"{path}: cannot read log: {exc.strerror or exc}") from None


def _build_catalog(path: PathLike, f: IO[bytes], size: int) -> _Catalog:
    cat = _Catalog(path=str(path), size=size)
    try:
        _read_header(cat, f)
    except (Short, struct.error):
        cat.header_problem = (
            f"{cat.path}: malformed Header record at byte {len(MAGIC)}; profile and library unknown"
        )
    reason = _load_summary(cat, f)
    if reason is None:
        cat.complete = True
        return cat
    # start over from the data section
    cat.schemas.clear()
    cat.channels.clear()
    cat.chunks.clear()
    cat.attachments.clear()
    cat.metadata_refs.clear()
    cat.stats = None
    _scan(cat, f, reason)
    # a closed log without chunk indexes (unchunked) or without a summary: complete
    # when the scan reached its DataEnd/Footer without damage
    cat.complete = cat.problem is None
    return cat


def _read_header(cat: _Catalog, f: IO[bytes]) -> None:
    head = _read_at(f, len(MAGIC), PREFIX_SIZE)
    if len(head) < PREFIX_SIZE:
        raise Short
    opcode, length = PREFIX.unpack(head)
    if opcode != OP_HEADER or length > 1 << 20:
        raise Short
    header = read_header(Cursor(f.read(length)))
    cat.profile = header.profile
    cat.library = header.library


def _load_summary(cat: _Catalog, f: IO[bytes]) -> str | None:
    """Read summary + footer; None when OK, else why not (the file is then scanned)."""
    size = cat.size
    magic = len(MAGIC)
    if size < magic + FOOTER_SIZE + magic:
        return "too short for a footer"
    tail = _read_at(f, size - FOOTER_SIZE - magic, FOOTER_SIZE + magic)
    footer = read_footer(tail)
    if tail[-magic:] != MAGIC or footer is None:
        return "no footer at the end of the file"
    summary_start, crc = footer.summary_start, footer.summary_crc
    if summary_start == 0:
        return "no summary section (the writer wrote none)"
    summary_end = size - FOOTER_SIZE - magic
    if not magic <= summary_start <= summary_end:
        return f"footer summary_start {summary_start} is outside the file ({size} bytes)"
    data = _read_at(f, summary_start, summary_end - summary_start)
    if crc != 0:
        computed = summary_crc(data, tail)
        if computed != crc:
            return f"summary CRC mismatch (stored 0x{crc:08X}, computed 0x{computed:08X})"
    pos = 0
    try:
        while pos < len(data):
            opcode, length = PREFIX.unpack_from(data, pos)
            body_start = pos + PREFIX_SIZE
            pos = body_start + length
            if pos > len(data):
                return (
                    f"summary record at byte {summary_start + body_start - PREFIX_SIZE} "
                    "overruns the summary"
                )
            cur = Cursor(data, body_start, pos)
            if opcode == OP_SCHEMA:
                _add_schema(cat, read_schema(cur))
            elif opcode == OP_CHANNEL:
                _add_channel(cat, read_channel(cur))
            elif opcode == OP_STATISTICS:
                cat.stats = read_statistics(cur)
            elif opcode == OP_CHUNK_INDEX:
                index = read_chunk_index(cur)
                if index.offset < magic or index.offset + index.length > summary_start:
                    return f"chunk index points outside the data section (offset {index.offset})"
                cat.chunks.append(
                    _ChunkRef(
                        index.offset,
                        index.length,
                        index.start,
                        index.end,
                        index.compression,
                        index.message_index_offsets,
                    )
                )
            elif opcode == OP_ATTACHMENT_INDEX:
                cat.attachments.append(read_attachment_index(cur))
            elif opcode == OP_METADATA_INDEX:
                cat.metadata_refs.append(read_metadata_index(cur))
    except (Short, struct.error):
        return f"summary record at byte {summary_start + pos} is malformed"
    if not cat.chunks and (cat.stats is None or cat.stats.message_count > 0):
        return "summary has no chunk index"  # unchunked or unindexed file: scan it
    return None


def _add_schema(cat: _Catalog, schema: Schema) -> None:
    cat.schemas[schema.id] = schema


def _add_channel(cat: _Catalog, channel: Channel) -> None:
    cat.channels[channel.id] = channel


def _scan(cat: _Catalog, f: IO[bytes], reason: str) -> None:
    """Walk the data section record by record, stopping at the first incomplete one."""
    size = cat.size
    cat.metadata = []
    pos = len(MAGIC)
    ended = False
    damage: str | None = None
    loose: list[tuple[int, int, int]] = []  # offset, length, log_time
    while pos < size:
        head = _read_at(f, pos, PREFIX_SIZE)
        if len(head) < PREFIX_SIZE:
            damage = f"file ends inside a record header at byte {pos}"
            break
        opcode, length = PREFIX.unpack(head)
        end = pos + PREFIX_SIZE + length
        if end > size:
            if PREFIX_SIZE + length > size:
                damage = (
                    f"{op_name(opcode)} record at byte {pos} declares {PREFIX_SIZE + length} "
                    f"bytes, more than the whole file ({size} bytes)"
                )
            else:
                damage = (
                    f"file ends inside the {op_name(opcode)} record at byte {pos} "
                    f"({size - pos} of {PREFIX_SIZE + length} bytes)"
                )
            break
        try:
            if opcode == OP_CHUNK:
                cur = Cursor(f.read(min(length, 4096)))
                chunk = read_chunk_head(cur)
                if cur.pos + chunk.records_length != length:
                    raise Short
                cat.chunks.append(
                    _ChunkRef(pos, PREFIX_SIZE + length, chunk.start, chunk.end, chunk.compression)
                )
            elif opcode == OP_MESSAGE:
                _cid, _seq, log_time, _pt = MESSAGE_HEAD.unpack(f.read(MESSAGE_HEAD_SIZE))
                loose.append((pos, PREFIX_SIZE + length, log_time))
            elif opcode == OP_ATTACHMENT:
                cur = Cursor(f.read(min(length, 1 << 16)))
                cat.attachments.append(read_attachment_head(cur, pos, PREFIX_SIZE + length))
            elif opcode in (OP_SCHEMA, OP_CHANNEL, OP_METADATA, OP_HEADER):
                cur = Cursor(f.read(length))
                if opcode == OP_SCHEMA:
                    _add_schema(cat, read_schema(cur))
                elif opcode == OP_CHANNEL:
                    _add_channel(cat, read_channel(cur))
                elif opcode == OP_METADATA:
                    cat.metadata.append(read_metadata_record(cur))
            elif opcode in (OP_DATA_END, OP_FOOTER):
                ended = True
                break
            elif opcode == 0:
                raise Short  # not a record: garbage or misalignment
        except (Short, struct.error):
            damage = f"malformed {op_name(opcode)} record at byte {pos}"
            break
        pos = end
    for i in range(0, len(loose), _LOOSE_GROUP):
        group = loose[i : i + _LOOSE_GROUP]
        times = [t for _, _, t in group]
        cat.chunks.append(
            _ChunkRef(
                group[0][0],
                0,
                min(times),
                max(times),
                loose=[(o, n) for o, n, _ in group],
            )
        )
    done = f"read {len(cat.chunks)} chunk(s) up to byte {pos} of {size}"
    if damage is not None:
        cat.problem = f"{cat.path}: {damage}; not closed (writer killed?) or cut: {done}"
    elif not ended:
        cat.problem = (
            f"{cat.path}: no footer: the writer did not close the log (killed, or a write "
            f"failed?); {done}, messages of its last unwritten chunk are lost"
        )
    elif reason.startswith(("no summary section", "summary has no chunk index")):
        cat.problem = None
    else:
        cat.problem = f"{cat.path}: {reason}; scanned the data section instead ({done})"


# ---------------------------------------------------------------------- chunk content
def _decompress(ref: _ChunkRef, data: bytes, usize: int, name: str) -> bytes:
    if ref.compression == "":
        return data
    if ref.compression == "zstd":
        import zstandard

        out: bytes = zstandard.ZstdDecompressor().decompress(data, max_output_size=usize)
        return out
    if ref.compression == "lz4":
        import lz4.frame

        out = lz4.frame.decompress(data)
        return out
    raise LogError(
        f"{name}: chunk at byte {ref.offset}: unsupported compression {ref.compression!r}"
    )


def _chunk_records(cat: _Catalog, f: IO[bytes], ref: _ChunkRef) -> bytes:
    """The uncompressed records of a chunk (CRC checked); LogError when unreadable."""
    where = f"{cat.path}: chunk at byte {ref.offset} (log time {ref.start}..{ref.end} ns)"
    raw = _read_at(f, ref.offset, ref.length)
    if len(raw) != ref.length:
        raise LogError(f"{where}: file ends inside it")
    try:
        opcode, length = PREFIX.unpack_from(raw)
        if opcode != OP_CHUNK:
            raise LogError(f"{where}: expected a Chunk record, found {op_name(opcode)}")
        if PREFIX_SIZE + length != ref.length:
            raise LogError(
                f"{where}: record declares {PREFIX_SIZE + length} bytes, its chunk index "
                f"{ref.length}"
            )
        cur = Cursor(raw, PREFIX_SIZE)
        head = read_chunk_head(cur)
        usize, crc = head.uncompressed_size, head.uncompressed_crc
        ref.compression = head.compression
        data = cur.take(head.records_length)
    except (Short, struct.error):
        raise LogError(f"{where}: malformed chunk header") from None
    if usize > MAX_CHUNK_UNCOMPRESSED or (ref.compression == "" and usize != len(data)):
        raise LogError(
            f"{where}: uncompressed size {usize} bytes is impossible "
            f"({len(data)} stored, limit {MAX_CHUNK_UNCOMPRESSED})"
        )
    try:
        records = _decompress(ref, data, usize, cat.path)
    except LogError:
        raise
    except Exception as exc:
        raise LogError(f"{where}: {ref.compression} decompression failed: {exc}") from None
    if len(records) != usize:
        raise LogError(f"{where}: uncompressed size {len(records)} != recorded {usize}")
    if crc != 0:
        computed = zlib.crc32(records)
        if computed != crc:
            raise LogError(f"{where}: CRC mismatch (stored 0x{crc:08X}, computed 0x{computed:08X})")
    return records


def _chunk_messages(
    cat: _Catalog, f: IO[bytes], ref: _ChunkRef, wanted: set[int] | None
) -> list[tuple[int, int, bytes]]:
    """(log_time, channel id, payload) of one chunk (or loose group), in file order.

    Channel/schema records found inside the chunk are added to the catalog.
    """
    out: list[tuple[int, int, bytes]] = []
    if ref.loose is not None:
        for offset, length in ref.loose:
            raw = _read_at(f, offset, length)
            if len(raw) == length:
                cid, _seq, log_time, _pt = MESSAGE_HEAD.unpack_from(raw, PREFIX_SIZE)
                if wanted is None or cid in wanted or cid not in cat.channels:
                    out.append((log_time, cid, raw[PREFIX_SIZE + MESSAGE_HEAD_SIZE :]))
        return out
    data = _chunk_records(cat, f, ref)
    pos = 0
    n = len(data)
    unpack_rec = PREFIX.unpack_from
    unpack_msg = MESSAGE_HEAD.unpack_from
    try:
        while pos < n:
            opcode, length = unpack_rec(data, pos)
            body = pos + PREFIX_SIZE
            pos = body + length
            if pos > n:
                raise Short
            if opcode == OP_MESSAGE:
                cid, _seq, log_time, _pt = unpack_msg(data, body)
                if wanted is None or cid in wanted or cid not in cat.channels:
                    out.append((log_time, cid, data[body + MESSAGE_HEAD_SIZE : pos]))
            elif opcode == OP_CHANNEL:
                _add_channel(cat, read_channel(Cursor(data, body, pos)))
            elif opcode == OP_SCHEMA:
                _add_schema(cat, read_schema(Cursor(data, body, pos)))
    except (Short, struct.error):
        raise LogError(
            f"{cat.path}: chunk at byte {ref.offset}: malformed record inside it after "
            f"{len(out)} message(s)"
        ) from None
    return out


class _Found:
    """The one-line problems of one read: the first MAX_PROBLEMS distinct ones, the rest counted."""

    __slots__ = ("lines", "more", "path")

    def __init__(self, path: PathLike) -> None:
        self.path = str(path)
        self.lines: list[str] = []
        self.more = 0

    def __bool__(self) -> bool:
        return bool(self.lines)

    def add(self, text: str) -> None:
        if text in self.lines:
            return
        if len(self.lines) < MAX_PROBLEMS:
            self.lines.append(text)
        else:
            self.more += 1

    def merge(self, other: _Found) -> None:
        for text in other.lines:
            self.add(text)
        self.more += other.more

    @property
    def count(self) -> int:
        return len(self.lines) + self.more

    def report(self) -> list[str]:
        """The kept lines, then one line counting the others."""
        if not self.more:
            return list(self.lines)
        return [*self.lines, f"{self.path}: ... and {self.more} more problem(s)"]


def _report(problems: _Found, text: str) -> None:
    problems.add(text)


def cap_problems(problems: Iterable[str], limit: int = MAX_PROBLEMS) -> list[str]:
    """``problems`` without repeats, at most ``limit`` of them, then one line counting the rest.

    For problems gathered from several reads (each already capped at MAX_PROBLEMS).
    """
    unique = list(dict.fromkeys(problems))
    if len(unique) <= limit:
        return unique
    more = 0
    for line in unique[limit:]:
        counted = _MORE.search(line)
        more += int(counted.group(1)) if counted else 1
    return [*unique[:limit], f"... and {more} more problem(s)"]


def _iter_raw(
    cat: _Catalog, f: IO[bytes], topics: set[str] | None, problems: _Found
) -> Iterator[tuple[int, int, bytes]]:
    """(log_time, channel id, payload) of every readable message, in log-time order.

    Chunks are loaded in order of their start time; messages are released once no
    chunk still to be loaded can contain an earlier one (chunks may overlap in time).
    """
    wanted: set[int] | None = None
    chunks = list(cat.chunks)
    if topics is not None:
        wanted = {cid for cid, ch in cat.channels.items() if ch.topic in topics}
        # skip chunks whose message indexes say they have none of the wanted channels
        chunks = [c for c in chunks if not c.index_offsets or wanted & c.index_offsets.keys()]
    chunks.sort(key=lambda c: (c.start, c.offset))
    key = itemgetter(0)
    pending: list[tuple[int, int, bytes]] = []
    for ref in chunks:
        k = bisect.bisect_right(pending, ref.start, key=key)
        if k:
            yield from pending[:k]
            del pending[:k]
        try:
            msgs = _chunk_messages(cat, f, ref, wanted)
        except LogError as exc:
            _report(problems, str(exc) + "; skipped it")
            continue
        except OSError as exc:
            _report(problems, f"{cat.path}: cannot read chunk at byte {ref.offset}: {exc}")
            continue
        if topics is not None:
            # channels defined inside chunks are only known now
            wanted = {cid for cid, ch in cat.channels.items() if ch.topic in topics}
            msgs = [m for m in msgs if m[1] in wanted]
        pending.extend(msgs)
        pending.sort(key=key)
    yield from pending


# ---------------------------------------------------------------------- public API
def _finish(problems: _Found, sink: Problems, what: str) -> None:
    if not problems:
        return
    if sink is not None:
        sink.extend(p for p in problems.report() if p not in sink)
        return
    raise LogError(f"{_first(problems)}; {what}")


def _first(problems: _Found) -> str:
    """The first problem with the number of the others, one line."""
    others = problems.count - 1
    return problems.lines[0] + (f" (+{others} more problem(s))" if others else "")


def iter_messages(
    path: PathLike, topics: Iterable[str] | None = None, *, problems: Problems = None
) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """Yield ``(topic, log_time_ns, decoded JSON)`` in log-time order.

    ``rig.CanFrame`` messages get their ``data`` decoded back to ``bytes``. With
    ``problems=None`` a damaged file raises one LogError after every readable message
    was yielded; pass a list to collect the one-line problems instead. A file that is
    missing or not MCAP raises LogError at the call, not at the first ``next()``.
    """
    _open(path)[0].close()
    wanted = None if topics is None else {topics} if isinstance(topics, str) else set(topics)
    return _iter_messages(path, wanted, problems, _Found(path))


def _iter_messages(
    path: PathLike, wanted: set[str] | None, problems: Problems, found: _Found, *, own: bool = True
) -> Generator[tuple[str, int, dict[str, Any]], None, None]:
    """Messages of ``wanted`` topics; problems go to ``found``, then (``own``) to ``problems``."""
    f, size = _open(path)
    count = 0
    try:
        cat = _catalog(path, f, size)
        if cat.problem is not None:
            found.add(cat.problem)
        frame_channels: dict[int, bool] = {}
        loads = json.loads
        a2b = binascii.a2b_base64
        for log_time, cid, payload in _iter_raw(cat, f, wanted, found):
            ch = cat.channels.get(cid)
            if ch is None:
                _report(found, f"{cat.path}: message(s) on unknown channel id {cid}; skipped")
                continue
            if ch.message_encoding != "json":
                _report(
                    found,
                    f"{cat.path}: channel {ch.topic}: message encoding {ch.message_encoding!r} "
                    "is not supported (json only); skipped",
                )
                continue
            try:
                obj = loads(payload)
                is_frame = frame_channels.get(cid)
                if is_frame is None:
                    schema = cat.schemas.get(ch.schema_id)
                    is_frame = frame_channels[cid] = (
                        schema is not None and schema.name == SCHEMA_FRAME
                    )
                if is_frame:
                    obj["data"] = a2b(obj["data"])
            except (ValueError, TypeError, KeyError, binascii.Error) as exc:
                _report(
                    found,
                    f"{cat.path}: channel {ch.topic}: undecodable message at log time "
                    f"{log_time} ns ({type(exc).__name__}); skipped",
                )
                continue
            if not isinstance(obj, dict):
                _report(found, f"{cat.path}: channel {ch.topic}: message is not a JSON object")
                continue
            count += 1
            yield ch.topic, log_time, obj
    finally:
        f.close()
    if own:
        _finish(found, problems, f"read {count} message(s)")


def iter_logged_frames(
    path: PathLike, *, messages: Iterable[str] | None = None, problems: Problems = None
) -> Generator[LoggedFrame, None, None]:
    """The CAN frames of ``/can/rx`` and ``/can/tx``, merged in log-time order.

    ``messages`` keeps only frames whose stored DBC message name is one of them. A
    truncated or damaged log is read as far as it goes; its problems are reported as by
    :func:`iter_messages` (one LogError at the end, or appended to ``problems``). A file
    that is missing or not MCAP raises LogError at the call. The file stays open while
    the generator runs; ``close()`` it to release the file before the end.
    """
    _open(path)[0].close()
    names = None if messages is None else {messages} if isinstance(messages, str) else set(messages)
    return _iter_logged_frames(path, names, problems)


def _iter_logged_frames(
    path: PathLike, names: set[str] | None, problems: Problems
) -> Generator[LoggedFrame, None, None]:
    found = _Found(path)
    count = 0
    with contextlib.closing(
        _iter_messages(path, {TOPIC_RX, TOPIC_TX}, None, found, own=False)
    ) as frames:
        for topic, log_time, obj in frames:
            frame = _logged_frame(path, topic, log_time, obj, names, found)
            if frame is not None:
                count += 1
                yield frame
    _finish(found, problems, f"read {count} frame(s)")


def _logged_frame(
    path: PathLike,
    topic: str,
    log_time: int,
    obj: dict[str, Any],
    names: set[str] | None,
    found: _Found,
) -> LoggedFrame | None:
    """``obj`` as a LoggedFrame; None when filtered out or malformed (then reported)."""
    message = obj.get("message")
    if not isinstance(message, str):
        message = ""
    if names is not None and message not in names:
        return None
    data = obj.get("data")
    ident = obj.get("id")
    channel = obj.get("bus", "")
    dlc = obj.get("dlc", len(data) if isinstance(data, bytes) else None)
    if not (
        isinstance(data, bytes)
        and isinstance(ident, int)
        and isinstance(dlc, int)
        and isinstance(channel, str)
    ):
        _report(
            found,
            f"{path}: {topic}: frame(s) without an int id/dlc, base64 data or str bus; skipped",
        )
        return None
    return LoggedFrame(
        log_time_ns=log_time,
        direction="rx" if topic == TOPIC_RX else "tx",
        channel=channel,
        arbitration_id=ident,
        is_extended_id=bool(obj.get("extended")),
        is_fd=bool(obj.get("fd")),
        is_error_frame=bool(obj.get("error")),
        is_remote_frame=bool(obj.get("remote")),
        bitrate_switch=bool(obj.get("brs")),
        error_state_indicator=bool(obj.get("esi")),
        dlc=dlc,
        data=data,
        message=message,
    )


def iter_frames(
    path: PathLike, *, messages: Iterable[str] | None = None, problems: Problems = None
) -> Generator[can.Message, None, None]:
    """The CAN frames of a rig log (``/can/rx`` and ``/can/tx``) as :class:`can.Message`,
    in log-time order: timestamp = log time in seconds (float), ``channel`` = the stored
    bus name, ``is_rx`` False for ``/can/tx``. Damage, filtering and closing as for
    :func:`iter_logged_frames` (see also :meth:`LoggedFrame.to_can_message`).
    """
    return _can_messages(iter_logged_frames(path, messages=messages, problems=problems))


def _can_messages(
    frames: Generator[LoggedFrame, None, None],
) -> Generator[can.Message, None, None]:
    with contextlib.closing(frames):
        for frame in frames:
            yield frame.to_can_message()


def read_channels(path: PathLike) -> list[ChannelSchema]:
    """Every channel the log defines (in channel id order) with its schema.

    Channels of a damaged log are those found while recovering it; channels that another
    writer defined only inside chunks are not listed (they are found when messages are read).
    """
    f, size = _open(path)
    try:
        cat = _catalog(path, f, size)
    finally:
        f.close()
    out: list[ChannelSchema] = []
    for cid in sorted(cat.channels):
        ch = cat.channels[cid]
        schema = cat.schemas.get(ch.schema_id)
        out.append(
            ChannelSchema(
                topic=ch.topic,
                message_encoding=ch.message_encoding,
                metadata=dict(ch.metadata),
                schema_name=schema.name if schema is not None else "",
                schema_encoding=schema.encoding if schema is not None else "",
                schema=schema.data if schema is not None else b"",
            )
        )
    return out


def read_attachments(path: PathLike, *, problems: Problems = None) -> dict[str, bytes]:
    """Attachments by name (a later one of the same name wins); CRCs are checked."""
    f, size = _open(path)
    found = _Found(path)
    try:
        out = _attachments(_catalog(path, f, size), f, found)
    except OSError as exc:
        raise LogError(f"{path}: cannot read log: {exc.strerror or exc}") from None
    finally:
        f.close()
    _finish(found, problems, f"read {len(out)} attachment(s)")
    return out


def _attachments(cat: _Catalog, f: IO[bytes], found: _Found) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    for ref in cat.attachments:
        raw = _read_at(f, ref.offset, ref.length)
        where = f"{cat.path}: attachment {ref.name!r} at byte {ref.offset}"
        try:
            opcode, length = PREFIX.unpack_from(raw)
            if opcode != OP_ATTACHMENT or PREFIX_SIZE + length != len(raw):
                raise Short
            attachment = read_attachment(Cursor(raw, PREFIX_SIZE))
        except (Short, struct.error):
            _report(found, f"{where}: malformed or cut; skipped")
            continue
        if not attachment.crc_ok:
            _report(found, f"{where}: CRC mismatch; skipped")
            continue
        out[attachment.name] = attachment.data
    return out


def _metadata(cat: _Catalog, f: IO[bytes], found: _Found) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    if cat.metadata is not None:
        for record in cat.metadata:
            out.setdefault(record.name, {}).update(record.data)
        return out
    for ref in cat.metadata_refs:
        raw = _read_at(f, ref.offset, ref.length)
        try:
            opcode, rlen = PREFIX.unpack_from(raw)
            if opcode != OP_METADATA or PREFIX_SIZE + rlen != len(raw):
                raise Short
            record = read_metadata_record(Cursor(raw, PREFIX_SIZE))
            out.setdefault(record.name, {}).update(record.data)
        except (Short, struct.error):
            _report(
                found, f"{cat.path}: metadata {ref.name!r} at byte {ref.offset}: malformed; skipped"
            )
    return out


def read_metadata(path: PathLike, *, problems: Problems = None) -> dict[str, dict[str, str]]:
    """Metadata records by name (records of the same name are merged)."""
    f, size = _open(path)
    found = _Found(path)
    try:
        out = _metadata(_catalog(path, f, size), f, found)
    finally:
        f.close()
    _finish(found, problems, f"read {len(out)} metadata record(s)")
    return out


def _index_times(f: IO[bytes], offset: int, cid: int) -> array[int] | None:
    head = _read_at(f, offset, MESSAGE_INDEX_PREFIX.size)
    if len(head) < MESSAGE_INDEX_PREFIX.size:
        return None
    opcode, _length, rcid, n = MESSAGE_INDEX_PREFIX.unpack(head)
    if opcode != OP_MESSAGE_INDEX or rcid != cid or n % 16:
        return None
    raw = f.read(n)
    if len(raw) != n:
        return None
    pairs = array("Q")
    pairs.frombytes(raw)
    if _BIG_ENDIAN:
        pairs.byteswap()
    return pairs[0::2]


def _times_from_indexes(cat: _Catalog, f: IO[bytes]) -> dict[int, tuple[int, int]] | None:
    """First/last log time per channel from the message indexes of the fewest chunks."""
    out: dict[int, tuple[int, int]] = {}
    for cid in cat.channels:
        with_c = [c for c in cat.chunks if cid in c.index_offsets]
        if not with_c:
            continue
        first: int | None = None
        for c in sorted(with_c, key=lambda c: c.start):
            if first is not None and c.start >= first:
                break
            times = _index_times(f, c.index_offsets[cid], cid)
            if times is None:
                return None
            if times:
                first = min(times) if first is None else min(first, min(times))
        last: int | None = None
        for c in sorted(with_c, key=lambda c: c.end, reverse=True):
            if last is not None and c.end <= last:
                break
            times = _index_times(f, c.index_offsets[cid], cid)
            if times is None:
                return None
            if times:
                last = max(times) if last is None else max(last, max(times))
        if first is not None and last is not None:
            out[cid] = (first, last)
    return out


def _verify_chunks(cat: _Catalog, f: IO[bytes], found: _Found) -> bool:
    """Check every chunk (read, decompress, CRC); False when one is damaged (reported)."""
    intact = True
    for ref in cat.chunks:
        if ref.loose is not None:
            continue
        try:
            _chunk_records(cat, f, ref)
        except LogError as exc:
            _report(found, str(exc) + "; skipped it")
            intact = False
    return intact


def read_info(path: PathLike, *, verify: bool = True) -> LogInfo:
    """Channels, counts, time range, attachments and metadata of a log.

    A damaged log does not raise: ``problems``/``problem`` say what is wrong (``complete``
    is False when its end is missing) and the counts cover what could be read. With
    ``verify`` (the default) every chunk is read and its CRC checked, and attachments'
    CRCs too, so that damage inside a closed log is found; ``verify=False`` trusts the
    summary of a closed log (fast: only message indexes are read).
    """
    f, size = _open(path)
    found = _Found(path)
    try:
        cat = _catalog(path, f, size)
        if cat.problem is not None:
            found.add(cat.problem)
        if cat.header_problem is not None and cat.complete:
            found.add(cat.header_problem)  # (a scan reports it as where it stopped)
        counts: dict[int, int] = {}
        ranges: dict[int, tuple[int, int]] | None = None
        if (
            cat.complete
            and cat.stats is not None
            and all(c.index_offsets for c in cat.chunks)
            and (not verify or _verify_chunks(cat, f, found))
        ):
            counts = dict(cat.stats.channel_message_counts)
            ranges = _times_from_indexes(cat, f)
        if ranges is None:  # count by reading every chunk
            counts = {}
            ranges = {}
            for ref in cat.chunks:
                try:
                    msgs = _chunk_messages(cat, f, ref, None)
                except LogError as exc:
                    _report(found, str(exc) + "; skipped it")
                    continue
                for log_time, cid, _payload in msgs:
                    counts[cid] = counts.get(cid, 0) + 1
                    r = ranges.get(cid)
                    if r is None:
                        ranges[cid] = (log_time, log_time)
                    elif log_time < r[0] or log_time > r[1]:
                        ranges[cid] = (min(r[0], log_time), max(r[1], log_time))
        metadata = _metadata(cat, f, found)
        if verify:
            _attachments(cat, f, found)
    except OSError as exc:
        raise LogError(f"{path}: cannot read log: {exc.strerror or exc}") from None
    finally:
        f.close()
    channels: list[ChannelInfo] = []
    for cid in sorted(cat.channels):
        ch = cat.channels[cid]
        schema = cat.schemas.get(ch.schema_id)
        r = ranges.get(cid)
        channels.append(
            ChannelInfo(
                topic=ch.topic,
                schema=schema.name if schema is not None else "",
                encoding=ch.message_encoding,
                count=counts.get(cid, 0),
                first_ns=r[0] if r else None,
                last_ns=r[1] if r else None,
            )
        )
    firsts = [c.first_ns for c in channels if c.first_ns is not None]
    lasts = [c.last_ns for c in channels if c.last_ns is not None]
    return LogInfo(
        path=str(path),
        channels=channels,
        start_ns=min(firsts) if firsts else None,
        end_ns=max(lasts) if lasts else None,
        message_count=sum(c.count for c in channels),
        attachments=[(a.name, a.media_type, a.data_size) for a in cat.attachments],
        metadata=metadata,
        complete=cat.complete,
        problem=_first(found) if found else None,
        profile=cat.profile,
        library=cat.library,
        size=size,
        chunk_count=sum(1 for c in cat.chunks if c.loose is None),
        compression=sorted({c.compression or "none" for c in cat.chunks if c.loose is None}),
        problems=found.report(),
    )


@dataclass(frozen=True)
class LogSpan:
    """What a log's records say of its extent without reading a chunk's content: its time span
    [ns since the Unix epoch] (None: no messages) and, for a closed log, its message count per topic
    (None: a log that was never closed, whose chunks would have to be read to count)."""

    start_ns: int | None
    end_ns: int | None
    counts: dict[str, int] | None


def read_span(path: PathLike) -> LogSpan:
    """The log's :class:`LogSpan`: from its summary's statistics when closed, else from the chunks'
    headers (a walk of the record headers, no decompression). LogError (one line) when it is not a
    log or cannot be read."""
    f, size = _open(path)
    try:
        cat = _catalog(path, f, size)
    finally:
        f.close()
    st = cat.stats
    if cat.complete and st is not None:  # a summary's statistics (a scan leaves none)
        counts = {cat.channels[cid].topic: n for cid, n in st.channel_message_counts.items() if cid in cat.channels}
        if st.message_count == 0:
            return LogSpan(None, None, counts)
        return LogSpan(st.message_start_time, st.message_end_time, counts)
    refs = cat.chunks
    if not refs:
        return LogSpan(None, None, None)
    return LogSpan(min(r.start for r in refs), max(r.end for r in refs), None)


def _fmt_s(ns: int) -> str:
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def _fmt_utc(ns: int) -> str:
    """``ns`` since the Unix epoch as ISO 8601 UTC to the nanosecond, e.g. 2026-01-01T00:00:00.000000000Z;
    a time no calendar date can show (a damaged or hand-made log) as raw seconds."""
    try:
        when = datetime.fromtimestamp(ns // 1_000_000_000, tz=UTC)
    except (OverflowError, OSError, ValueError):
        return f"{_fmt_s(ns)} s"
    return f"{when:%Y-%m-%dT%H:%M:%S}.{ns % 1_000_000_000:09d}Z"


def _rate_hz(c: ChannelInfo) -> str:
    """Messages per second over a channel's span: (count - 1) / (last - first); '-' below 2 messages."""
    if c.first_ns is None or c.last_ns is None or c.count < 2 or c.last_ns <= c.first_ns:
        return "-"
    rate = (c.count - 1) * 1e9 / (c.last_ns - c.first_ns)
    return f"{rate:.1f}" if rate >= 10 else f"{rate:.3g}"


def _fmt_size(n: int) -> str:
    if n < 1024:
        return f"{n} B"
    if n < 1024 * 1024:
        return f"{n / 1024:.1f} KiB"
    return f"{n / (1024 * 1024):.1f} MiB"


def format_info(info: LogInfo) -> str:
    """Human text for ``rig log info FILE``."""
    lines: list[str] = []
    state = "complete" if info.complete else "INCOMPLETE (not closed or cut)"
    if info.complete and info.problems:
        state = "complete, DAMAGED"
    lines.append(f"file:      {info.path}  ({_fmt_size(info.size)}, {state})")
    if info.profile or info.library:
        lines.append(f"profile:   {info.profile or '-'}   library: {info.library or '-'}")
    for problem in info.problems:
        lines.append(f"problem:   {problem}")
    lines.append(
        f"chunks:    {info.chunk_count}  compression: {', '.join(info.compression) or '-'}"
    )
    lines.append(f"messages:  {info.message_count}")
    if info.start_ns is not None and info.end_ns is not None:
        duration = (info.end_ns - info.start_ns) / 1e9
        lines.append(
            f"time:      {_fmt_utc(info.start_ns)} .. {_fmt_utc(info.end_ns)}  ({duration:.3f} s)"
        )
        lines.append(f"           {info.start_ns} ns .. {info.end_ns} ns (since the Unix epoch)")
    else:
        lines.append("time:      - (no messages)")
    lines.append(f"channels:  {len(info.channels)}  (rate over each channel's span; times from the log start)")
    if info.channels:
        tw = max(len("topic"), *(len(c.topic) for c in info.channels))
        sw = max(len("schema"), *(len(c.schema) for c in info.channels))
        lines.append(f"  {'topic':<{tw}}  {'schema':<{sw}}  {'count':>9}  {'rate_hz':>9}  first_s .. last_s")
        t0 = info.start_ns
        for c in info.channels:
            span = (
                f"{(c.first_ns - t0) / 1e9:+.6f} .. {(c.last_ns - t0) / 1e9:+.6f}"
                if c.first_ns is not None and c.last_ns is not None and t0 is not None
                else "-"
            )
            lines.append(f"  {c.topic:<{tw}}  {c.schema:<{sw}}  {c.count:>9}  {_rate_hz(c):>9}  {span}")
    lines.append(f"attachments: {len(info.attachments)}")
    for name, media_type, size in info.attachments:
        lines.append(f"  {name}  {media_type}  {size} bytes")
    lines.append(f"metadata:  {len(info.metadata)}")
    for name, values in info.metadata.items():
        lines.append(f"  {name}:")
        for key, value in values.items():
            shown = value if len(value) <= 120 else value[:117] + "..."
            lines.append(f"    {key} = {shown}")
    return "\n".join(lines)


__all__ = [
    "MAX_PROBLEMS",
    "ChannelInfo",
    "ChannelSchema",
    "LogInfo",
    "LogSpan",
    "LoggedFrame",
    "Problems",
    "cap_problems",
    "format_info",
    "iter_frames",
    "iter_logged_frames",
    "iter_messages",
    "read_attachments",
    "read_channels",
    "read_info",
    "read_metadata",
    "read_span",
]
