"""MCAP run-log writer, built for the rig's 1 kHz loop thread.

One file per run, self-contained and readable by Foxglove: CAN frames, decoded signals,
node values, loop statistics and events as JSON messages with jsonschema schemas (see
:mod:`rig.log.schemas` for the channel layout), plus the DBC files / rig config as
attachments and run metadata.

Speed
    The MCAP records are serialised with the precompiled :mod:`struct` layouts and
    ``pack_*`` codecs of :mod:`rig.log.records` rather than through ``mcap.writer.Writer``
    (which builds a dataclass and several BytesIO writes per message); ``frame()`` packs
    its Message record inline with the shared ``MESSAGE_PREFIX`` struct. A frame's JSON is formatted directly from precomputed pieces
    (no ``json.dumps``, base64 via ``binascii.b2a_base64``); signal/node samples use a
    per-message ``%r`` template while their keys and value types stay the same. The
    output is plain MCAP: ``mcap.reader.make_reader`` reads it (the tests check this).

Chunks
    Messages are appended to an in-memory chunk; when it reaches ``chunk_size`` bytes
    (uncompressed) it is compressed, written together with its message indexes and the
    file is flushed to the OS. That happens inside the calling (loop) thread, so the
    call that closes a chunk is slower: ``chunk_close_max_ns`` / ``chunk_close_total_ns``
    record it (``bench/bench_log.py`` measures zstd vs lz4). Measured on the 2-vCPU dev
    VM with CAN-frame JSON: a 512 KiB chunk closes in ~1.1 ms with zstd (level 1),
    ~0.9 ms with lz4, ~0.6 ms uncompressed; 128 KiB in ~0.35 ms at the same ratio
    (~26 bytes/frame on disk with zstd, ~44 with lz4, ~205 without). A 1 kHz loop
    that must not overrun a cycle should pass ``chunk_size=128 * 1024``.

Stopping
    * ``close()`` (or the context manager, or the loop's ``finally``) writes the last
      chunk, the summary and the footer. Ctrl-C in the thread that writes is safe: every
      call commits its state in one step, so a KeyboardInterrupt between bytecodes
      leaves nothing half-written that ``close()`` would trip on, and a chunk whose file
      write was interrupted is cut off and written again.
    * A write that fails (disk full, I/O error) stops the log at that first failure:
      the call raises one :class:`~rig.errors.LogError` naming the file and the cause,
      the file is cut back to its last complete record (no partial chunk at its end)
      and closed; it then reads like a log whose writer was killed (below). The writer
      is closed from then on: every later write raises LogError repeating that first
      cause, ``close()`` does nothing and raises nothing, :attr:`RunLogWriter.error`
      is the LogError that was raised. The messages of the chunk whose write failed
      are lost.
    * A writer that cannot create its file or write its header raises one LogError and
      leaves no file behind (a regular file it created or truncated is removed; a
      device such as ``/dev/full`` is left alone); it holds no open file afterwards.
    * SIGKILL / power loss: no summary and no footer. Every chunk that was completed
      before is on disk (the file is flushed after each chunk, not fsynced), and
      :mod:`rig.log.reader` recovers them by scanning; the messages of the chunk being
      built are lost (at most ``chunk_size`` bytes). ``flush()`` closes the current
      chunk early when the loop wants a bound on that loss in time.

Not thread-safe: one thread (the loop) writes; others must hand their data to it.
"""

from __future__ import annotations

import binascii
import contextlib
import itertools
import json
import math
import os
import stat
import struct
import sys
import time
import zlib
from array import array
from collections.abc import Callable, Mapping
from json.encoder import encode_basestring
from pathlib import Path
from types import TracebackType
from typing import Any, Final

from rig.errors import LogError
from rig.log.records import (
    MAGIC,
    MESSAGE_HEAD_SIZE,
    MESSAGE_PREFIX,
    OP_ATTACHMENT_INDEX,
    OP_CHANNEL,
    OP_CHUNK_INDEX,
    OP_MESSAGE,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    AttachmentIndex,
    ChunkIndex,
    Statistics,
    pack_attachment,
    pack_attachment_index,
    pack_channel,
    pack_chunk_head,
    pack_chunk_index,
    pack_data_end,
    pack_footer,
    pack_header,
    pack_message_index_head,
    pack_metadata,
    pack_metadata_index,
    pack_schema,
    pack_statistics,
    pack_summary_offset,
)
from rig.log.schemas import (
    EVENT_SCHEMA,
    FRAME_SCHEMA,
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    SCHEMA_EVENT,
    SCHEMA_FRAME,
    SCHEMA_NODE_PREFIX,
    SCHEMA_SIGNALS_PREFIX,
    SCHEMA_STATS,
    TEST_TOPICS,
    TOPIC_EVENTS,
    TOPIC_NODES_PREFIX,
    TOPIC_RX,
    TOPIC_SIGNALS_PREFIX,
    TOPIC_STATS,
    TOPIC_TX,
    node_schema,
    schema_bytes,
    signals_schema,
    stats_schema,
    test_record_schema,
)

COMPRESSIONS: Final = ("zstd", "lz4", "none")
ZSTD_LEVEL: Final = 1  # level 1 vs 3: ~same ratio on CAN JSON, markedly faster chunk close
MIN_CHUNK_SIZE: Final = 1024
MAX_CHUNK_SIZE: Final = 64 * 1024 * 1024
MAX_TIME_NS: Final = 2**64 - 1
FD_LENGTHS: Final = frozenset((0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64))

# the shared Message record layout, bound here for the hot path (frame, _put)
_MSG = MESSAGE_PREFIX
_MSG_FIXED: Final = MESSAGE_HEAD_SIZE  # bytes of a Message record body before its data
_B2A = binascii.b2a_base64
_BIG_ENDIAN: Final = sys.byteorder == "big"

_FLAG_NAMES = ("extended", "fd", "error", "remote", "brs", "esi")
# (extended, fd, error, remote, brs, esi) -> the JSON fragment of the six booleans
_FLAGS: dict[tuple[bool, ...], bytes] = {
    combo: ",".join(
        f'"{name}":{"true" if on else "false"}' for name, on in zip(_FLAG_NAMES, combo, strict=True)
    ).encode()
    for combo in itertools.product((False, True), repeat=6)
}
_FRAME_JSON = b'{"bus":%b,"id":%d,%b,"dlc":%d,"data":"%b","message":%b}'

_STRICT_JSON = json.JSONEncoder(allow_nan=False, separators=(",", ":"), check_circular=False)
_FLOAT_REPR = float.__repr__


def _json_value(value: Any) -> str:
    """One value as JSON text; non-finite floats become null (JSON has no NaN)."""
    kind = type(value)
    if kind is float:
        return _FLOAT_REPR(value) if value - value == 0.0 else "null"
    if kind is bool:
        return "true" if value else "false"
    if kind is int:
        return str(value)
    if kind is str:
        return encode_basestring(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(int(value))
    if isinstance(value, float):
        return _json_value(float(value))
    if isinstance(value, str):
        return encode_basestring(str(value))
    if value is None:
        return "null"
    item = getattr(value, "item", None)  # numpy scalar
    if callable(item):
        return _json_value(item())
    name = getattr(value, "name", None)  # cantools NamedSignalValue
    if isinstance(name, str) and hasattr(value, "value"):
        return encode_basestring(name)
    raise TypeError(type(value).__name__)


def _plain(value: Any) -> Any:
    """A JSON-able copy of ``value``: non-finite floats -> None, numpy -> Python, tuples -> lists."""
    if isinstance(value, bool | int | str) or value is None:
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    item = getattr(value, "item", None)
    if callable(item):
        return _plain(item())
    name = getattr(value, "name", None)
    if isinstance(name, str) and hasattr(value, "value"):
        return name
    raise TypeError(type(value).__name__)


class _Channel:
    """A registered channel; ``encode`` turns one sample mapping into JSON bytes."""

    __slots__ = ("id", "keys", "template", "topic", "types")

    def __init__(self, channel_id: int, topic: str) -> None:
        self.id = channel_id
        self.topic = topic
        self.keys: tuple[str, ...] = ()
        self.types: tuple[type, ...] = ()
        self.template: str | None = None

    def encode(self, values: Mapping[str, Any]) -> bytes:
        vals = tuple(values.values())
        types = tuple(map(type, vals))
        keys = tuple(values)
        if self.template is not None and types == self.types and keys == self.keys:
            try:
                total = sum(vals)
                if total - total == 0:  # all finite
                    return (self.template % vals).encode()
            except OverflowError:
                pass
        elif keys and all(t is float or t is int for t in types):
            # (re)build the fast template for this key/type layout
            self.keys, self.types = keys, types
            self.template = (
                "{"
                + ",".join(encode_basestring(str(k)).replace("%", "%%") + ":%r" for k in keys)
                + "}"
            )
        parts = [
            encode_basestring(str(k)) + ":" + _json_value(v)
            for k, v in zip(keys, vals, strict=True)
        ]
        return ("{" + ",".join(parts) + "}").encode()


class _Chunk:
    """The chunk being built; replaced (never cleared) so a reset is one assignment."""

    __slots__ = (
        "buf",
        "committed",
        "compressed_size",
        "end",
        "length",
        "message_index_length",
        "message_index_offsets",
        "offs",
        "offset",
        "start",
        "times",
        "totals",
        "uncompressed_size",
    )

    def __init__(self, n_channels: int) -> None:
        self.buf = bytearray()
        self.committed = 0  # bytes of buf that hold complete, indexed messages
        # per channel id (index 0 unused): log times and offsets of its messages in buf
        self.times: list[array[int]] = [array("Q") for _ in range(n_channels + 1)]
        self.offs: list[array[int]] = [array("Q") for _ in range(n_channels + 1)]
        # filled in when the chunk is written
        self.offset = 0
        self.length = 0
        self.start = 0
        self.end = 0
        self.compressed_size = 0
        self.uncompressed_size = 0
        self.message_index_offsets: dict[int, int] = {}
        self.message_index_length = 0
        # channel id -> message count over all chunks up to this one
        self.totals: dict[int, int] = {}


class RunLogWriter:
    """Write one rig run to an MCAP file (context manager; ``close()`` is safe twice).

    ``compression`` is ``"zstd"`` (default, level 1), ``"lz4"`` or ``"none"``;
    ``chunk_size`` is the uncompressed chunk size in bytes; ``profile`` goes into the
    MCAP header. Times are integer nanoseconds (``log_time_ns``); the record's
    publish_time is the same value. After ``close()`` every write raises
    :class:`~rig.errors.LogError`.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        compression: str = "zstd",
        chunk_size: int = 512 * 1024,
        profile: str = "rig",
    ) -> None:
        self.path = Path(path)
        self._name = str(path)
        # closed until the file is open and its head written: close() of a writer whose
        # __init__ failed has nothing to do
        self._closed = True
        self._fd = -1
        self._error: LogError | None = None
        self._failure = ""
        if compression not in COMPRESSIONS:
            raise LogError(
                f"{self._name}: compression must be one of {', '.join(COMPRESSIONS)}, "
                f"got {compression!r}"
            )
        if (
            not isinstance(chunk_size, int)
            or isinstance(chunk_size, bool)
            or not MIN_CHUNK_SIZE <= chunk_size <= MAX_CHUNK_SIZE
        ):
            raise LogError(
                f"{self._name}: chunk_size must be an int in {MIN_CHUNK_SIZE}..{MAX_CHUNK_SIZE} "
                f"bytes, got {chunk_size!r}"
            )
        if not isinstance(profile, str):
            raise LogError(f"{self._name}: profile must be a str, got {profile!r}")
        self.compression = compression
        self.chunk_size = chunk_size
        self._compress_name = "" if compression == "none" else compression
        self._compress: Callable[[bytes | bytearray], bytes] = _make_compressor(compression)
        import numpy

        self._np = numpy

        self._pos = 0  # bytes of the file known to be completely written
        self._schemas: list[tuple[int, bytes]] = []  # (id, Schema record)
        self._channels: list[_Channel] = []  # index = channel id - 1
        self._channel_records: list[bytes] = []
        self._signals: dict[str, _Channel] = {}
        self._nodes: dict[str, _Channel] = {}
        self._stats_channel: _Channel | None = None
        self._test_channels: dict[str, _Channel] = {}
        self._json_str: dict[str, bytes] = {}
        self._attachment_index: list[bytes] = []
        self._metadata_index: list[bytes] = []
        self._done: list[_Chunk] = []
        self.chunk_close_max_ns = 0
        self.chunk_close_total_ns = 0

        self._chunk = _Chunk(0)
        try:
            # unbuffered: every record reaches the OS whole or is cut off (see _write)
            self._fd = os.open(
                self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_BINARY", 0), 0o666
            )
        except OSError as exc:
            raise LogError(f"{self._name}: cannot create log file: {_cause(exc)}") from None
        try:
            from rig import __version__

            library = f"hil-rig {__version__} rig.log"
            self._write(MAGIC, pack_header(profile, library))
            frame_schema = self._add_schema(SCHEMA_FRAME, FRAME_SCHEMA)
            self._rx = self._add_channel(TOPIC_RX, frame_schema, {"direction": "rx"})
            self._tx = self._add_channel(TOPIC_TX, frame_schema, {"direction": "tx"})
            self._events = self._add_channel(
                TOPIC_EVENTS, self._add_schema(SCHEMA_EVENT, EVENT_SCHEMA)
            )
        except OSError as exc:
            self._discard()
            raise LogError(f"{self._name}: cannot write log file: {_cause(exc)}") from None
        except BaseException:
            self._discard()
            raise
        self._closed = False

    # ------------------------------------------------------------------ context manager
    def __enter__(self) -> RunLogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        """True after ``close()``, after a failed write, and when ``__init__`` failed."""
        return self._closed

    @property
    def error(self) -> LogError | None:
        """The LogError of the write failure that stopped the log; None while none did."""
        return self._error

    # ------------------------------------------------------------------ low level
    def _write(self, *parts: bytes | bytearray) -> None:
        """Append records to the file; ``_pos`` only advances once all of them are written.

        One ``os.write`` loop (short writes continue); an OSError leaves the file
        possibly holding part of them beyond ``_pos``: the caller cuts it (``_fail``).
        """
        data = parts[0] if len(parts) == 1 else b"".join(parts)
        view = memoryview(data)
        fd = self._fd
        done = 0
        total = len(view)
        while done < total:
            done += os.write(fd, view[done:])
        self._pos += total

    def _fail(self, what: str, exc: OSError) -> LogError:
        """Stop the log at its first write failure: cut the partial record, close the file."""
        where = f"ends at byte {self._pos}, its last complete record"
        with contextlib.suppress(OSError):
            if stat.S_ISREG(os.fstat(self._fd).st_mode):
                os.ftruncate(self._fd, self._pos)
        with contextlib.suppress(OSError):
            if os.fstat(self._fd).st_size > self._pos:
                where = f"could not be cut back to byte {self._pos}, its last complete record"
        done = self._done[-1].totals if self._done else {}
        self._closed = True
        with contextlib.suppress(OSError):
            self._close_fd()
        self._failure = f"cannot write {what}: {_cause(exc)}"
        self._error = LogError(
            f"{self._name}: {self._failure}; the log stopped there: the file {where} "
            f"({sum(done.values())} message(s) readable, no summary)"
        )
        return self._error

    def _close_fd(self) -> None:
        fd, self._fd = self._fd, -1
        if fd >= 0:
            os.close(fd)

    def _discard(self) -> None:
        """After a failed ``__init__``: close the file, remove it if it is ours and regular."""
        fd = self._fd
        try:
            mine = os.fstat(fd)
            if stat.S_ISREG(mine.st_mode) and os.path.samestat(mine, os.stat(self.path)):
                os.unlink(self.path)
        except OSError:
            pass
        finally:
            with contextlib.suppress(OSError):
                self._close_fd()

    def _closed_error(self, what: str) -> LogError:
        if self._error is not None:
            return LogError(
                f"{self._name}: cannot write {what}: the log stopped at an earlier write "
                f"failure ({self._failure})"
            )
        return LogError(f"{self._name}: cannot write {what}: the log is closed")

    def _add_schema(self, name: str, schema: Mapping[str, Any]) -> int:
        schema_id = len(self._schemas) + 1
        data = schema_bytes(schema)
        rec = pack_schema(schema_id, name, SCHEMA_ENCODING, data)
        self._write(rec)
        self._schemas.append((schema_id, rec))
        return schema_id

    def _add_channel(
        self, topic: str, schema_id: int, metadata: Mapping[str, str] | None = None
    ) -> _Channel:
        channel_id = len(self._channels) + 1
        if channel_id > 0xFFFF:
            raise LogError(f"{self._name}: too many channels (limit 65535) for topic {topic!r}")
        rec = pack_channel(channel_id, schema_id, topic, MESSAGE_ENCODING, metadata or {})
        self._write(rec)
        channel = _Channel(channel_id, topic)
        # the current chunk gets the new channel's index arrays before it is listed
        self._chunk.times.append(array("Q"))
        self._chunk.offs.append(array("Q"))
        self._channel_records.append(rec)
        self._channels.append(channel)
        return channel

    def _object_channel(
        self, topic: str, schema_name: str, schema: Mapping[str, Any], what: str
    ) -> _Channel:
        if self._closed:
            raise self._closed_error(what)
        try:
            return self._add_channel(topic, self._add_schema(schema_name, schema))
        except OSError as exc:
            raise self._fail(f"{what} channel", exc) from None

    def _put(self, channel: _Channel, log_time_ns: int, payload: bytes, what: str) -> None:
        """Append one Message record to the current chunk (one-step commit)."""
        chunk = self._chunk
        buf = chunk.buf
        off = len(buf)
        try:
            buf += (
                _MSG.pack(
                    OP_MESSAGE, _MSG_FIXED + len(payload), channel.id, 0, log_time_ns, log_time_ns
                )
                + payload
            )
        except struct.error:
            raise self._time_error(what, log_time_ns) from None
        chunk.times[channel.id].append(log_time_ns)
        chunk.offs[channel.id].append(off)
        chunk.committed = len(buf)
        if len(buf) >= self.chunk_size:
            self._finish_chunk()

    def _time_error(self, what: str, log_time_ns: object) -> LogError:
        return LogError(
            f"{self._name}: {what} log_time_ns must be an int in 0..{MAX_TIME_NS}, "
            f"got {log_time_ns!r}"
        )

    def _json_string(self, text: str) -> bytes:
        cached = self._json_str.get(text)
        if cached is None:
            if not isinstance(text, str):
                raise LogError(f"{self._name}: frame channel/message must be a str, got {text!r}")
            cached = self._json_str[text] = encode_basestring(text).encode()
        return cached

    def _finish_chunk(self) -> None:
        """Compress and write the current chunk with its message indexes, then flush."""
        chunk = self._chunk
        if self._done and self._done[-1] is chunk:  # interrupted right after the commit
            self._chunk = _Chunk(len(self._channels))
            return
        committed = chunk.committed
        buf = chunk.buf
        if len(buf) > committed:
            del buf[committed:]
        used: list[tuple[int, array[int], array[int]]] = []
        for cid in range(1, len(chunk.offs)):
            offs, times = chunk.offs[cid], chunk.times[cid]
            n = len(offs)
            while n and offs[n - 1] >= committed:
                n -= 1
            if n < len(offs):
                del offs[n:]
            if len(times) > n:
                del times[n:]
            if n:
                used.append((cid, times, offs))
        if not used:
            return
        t0 = time.perf_counter_ns()
        crc = zlib.crc32(buf)
        compressed = self._compress(buf)
        # min()/max() over an array('Q') box every element (~0.1 µs each): use numpy
        all_times = array("Q")
        for _, times, _ in used:
            all_times.extend(times)
        view = self._np.frombuffer(all_times, dtype=self._np.uint64)
        start, end = int(view.min()), int(view.max())
        chunk_head = pack_chunk_head(
            start, end, len(buf), crc, self._compress_name, len(compressed)
        )
        chunk_offset = self._pos
        pos = chunk_offset + len(chunk_head) + len(compressed)
        totals = dict(self._done[-1].totals) if self._done else {}
        index_offsets: dict[int, int] = {}
        index_records: list[bytes] = []
        for cid, times, offs in used:
            n = len(times)
            pairs = array("Q", bytes(16 * n))
            pairs[0::2] = times
            pairs[1::2] = offs
            if _BIG_ENDIAN:
                pairs.byteswap()
            rec = pack_message_index_head(cid, 16 * n)
            index_offsets[cid] = pos
            index_records.append(rec)
            index_records.append(pairs.tobytes())
            pos += len(rec) + 16 * n
            totals[cid] = totals.get(cid, 0) + n
        try:
            self._write(chunk_head, compressed, *index_records)
        except OSError as exc:
            raise self._fail(f"chunk at byte {chunk_offset}", exc) from None
        chunk.offset = chunk_offset
        chunk.length = len(chunk_head) + len(compressed)
        chunk.start, chunk.end = start, end
        chunk.compressed_size = len(compressed)
        chunk.uncompressed_size = len(buf)
        chunk.message_index_offsets = index_offsets
        chunk.message_index_length = pos - chunk_offset - chunk.length
        chunk.totals = totals
        self._done.append(chunk)  # commit
        self._chunk = _Chunk(len(self._channels))
        chunk.buf = bytearray()
        chunk.times = chunk.offs = []
        dt = time.perf_counter_ns() - t0
        self.chunk_close_total_ns += dt
        if dt > self.chunk_close_max_ns:
            self.chunk_close_max_ns = dt

    # ------------------------------------------------------------------ public API
    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far per topic (including the chunk being built)."""
        totals = self._done[-1].totals if self._done else {}
        chunk = self._chunk
        out: dict[str, int] = {}
        for channel in self._channels:
            cid = channel.id
            done = totals.get(cid, 0)
            current = len(chunk.offs[cid]) if cid < len(chunk.offs) else 0
            out[channel.topic] = done + current
        return out

    @property
    def chunk_count(self) -> int:
        """Chunks written to the file so far."""
        return len(self._done)

    def frame(
        self,
        log_time_ns: int,
        direction: str,
        arbitration_id: int,
        data: bytes,
        *,
        is_extended: bool = False,
        is_fd: bool = False,
        is_error: bool = False,
        is_remote: bool = False,
        bitrate_switch: bool = False,
        error_state_indicator: bool = False,
        dlc: int | None = None,
        channel: str = "can0",
        message: str | None = None,
    ) -> None:
        """Log one CAN frame on ``/can/rx`` or ``/can/tx`` (``direction`` "rx"/"tx").

        ``dlc`` is only needed for remote frames (requested length); otherwise it is
        ``len(data)``. ``message`` is the DBC message name when known (stored as "" otherwise).
        """
        if self._closed:
            raise self._closed_error("frame")
        if direction == "rx":
            chan = self._rx
        elif direction == "tx":
            chan = self._tx
        else:
            raise LogError(f'{self._name}: frame direction must be "rx" or "tx", got {direction!r}')
        try:
            n = len(data)
        except TypeError:
            raise LogError(
                f"{self._name}: frame {_hex(arbitration_id)} data must be bytes, got {type(data).__name__}"
            ) from None
        if is_fd:
            if n not in FD_LENGTHS or is_remote:
                raise LogError(
                    f"{self._name}: CAN FD frame {_hex(arbitration_id)} must have a length in "
                    f"{sorted(FD_LENGTHS)} and no RTR, got {n} bytes remote={bool(is_remote)}"
                )
        elif n > 8:
            raise LogError(
                f"{self._name}: classic CAN frame {_hex(arbitration_id)} has at most 8 data bytes, got {n}"
            )
        limit = 0x1FFFFFFF if is_extended or is_error else 0x7FF
        if not 0 <= arbitration_id <= limit:
            raise LogError(
                f"{self._name}: frame arbitration_id must be in 0..0x{limit:X} "
                f"(extended={bool(is_extended)}), got {arbitration_id!r}"
            )
        if dlc is None:
            dlc = n
        elif not (is_remote and 0 <= dlc <= 8):
            raise LogError(
                f"{self._name}: frame {_hex(arbitration_id)} dlc may only be given for a remote "
                f"frame, 0..8, got {dlc!r}"
            )
        flags = _FLAGS.get(
            (is_extended, is_fd, is_error, is_remote, bitrate_switch, error_state_indicator)
        )
        if flags is None:
            flags = _FLAGS[
                (
                    bool(is_extended),
                    bool(is_fd),
                    bool(is_error),
                    bool(is_remote),
                    bool(bitrate_switch),
                    bool(error_state_indicator),
                )
            ]
        try:
            bus = self._json_str.get(channel) or self._json_string(channel)
            name = (
                b'""'
                if message is None
                else (self._json_str.get(message) or self._json_string(message))
            )
            payload = _FRAME_JSON % (
                bus,
                arbitration_id,
                flags,
                dlc,
                _B2A(data, newline=False),
                name,
            )
        except TypeError:
            raise LogError(
                f"{self._name}: frame {_hex(arbitration_id)} needs an int id, bytes data and "
                f"str channel/message, got {type(arbitration_id).__name__}, "
                f"{type(data).__name__}, {type(channel).__name__}, {type(message).__name__}"
            ) from None
        # inlined _put
        chunk = self._chunk
        buf = chunk.buf
        off = len(buf)
        try:
            buf += (
                _MSG.pack(
                    OP_MESSAGE, _MSG_FIXED + len(payload), chan.id, 0, log_time_ns, log_time_ns
                )
                + payload
            )
        except struct.error:
            raise self._time_error("frame", log_time_ns) from None
        chunk.times[chan.id].append(log_time_ns)
        chunk.offs[chan.id].append(off)
        chunk.committed = len(buf)
        if len(buf) >= self.chunk_size:
            self._finish_chunk()

    def signals(
        self, log_time_ns: int, message: str, values: Mapping[str, float | int | str]
    ) -> None:
        """Log one decoded instance of ``message`` on ``/signals/<message>``.

        The channel and its schema (signal names as number/string fields) are created on
        the first call for that message. Non-finite floats are stored as null.
        """
        self._keyed(self._signals, log_time_ns, message, values, TOPIC_SIGNALS_PREFIX, SCHEMA_SIGNALS_PREFIX,
                    signals_schema, "signals of", "number/str")

    def node(
        self, log_time_ns: int, node: str, values: Mapping[str, float | int | str | bool]
    ) -> None:
        """Log one sample of a node's outputs/state on ``/nodes/<node>``."""
        self._keyed(self._nodes, log_time_ns, node, values, TOPIC_NODES_PREFIX, SCHEMA_NODE_PREFIX,
                    node_schema, "node", "bool/number/str")

    def _keyed(self, channels: dict[str, Any], log_time_ns: int, name: str, values: Mapping[str, Any],
               topic_prefix: str, schema_prefix: str, make_schema: Any, what: str, kinds: str) -> None:
        """One JSON object on ``<topic_prefix><name>``, its channel created on first use."""
        chan = channels.get(name)
        if chan is None:
            if not isinstance(name, str) or not name:
                raise LogError(f"{self._name}: {what} name must be a non-empty str, got {name!r}")
            chan = channels[name] = self._object_channel(
                topic_prefix + name, schema_prefix + name, make_schema(name, values), f"{what} {name}"
            )
        elif self._closed:
            raise self._closed_error(f"{what} {name}")
        try:
            payload = chan.encode(values)
        except (TypeError, AttributeError) as exc:
            raise LogError(f"{self._name}: {what} {name} values must map str to {kinds}, got a {exc}") from None
        self._put(chan, log_time_ns, payload, f"{what} {name}")

    def stats(self, log_time_ns: int, stats: Mapping[str, Any]) -> None:
        """Log a loop statistics sample (a JSON-able nested mapping) on ``/rig/stats``."""
        chan = self._stats_channel
        if chan is None:
            if not isinstance(stats, Mapping):
                raise LogError(f"{self._name}: stats must be a mapping, got {type(stats).__name__}")
            chan = self._stats_channel = self._object_channel(
                TOPIC_STATS,
                SCHEMA_STATS,
                stats_schema(_plain_or_error(self._name, "stats", stats)),
                "stats",
            )
        elif self._closed:
            raise self._closed_error("stats")
        self._put(chan, log_time_ns, _dumps(self._name, "stats", stats), "stats")

    def test_record(self, log_time_ns: int, kind: str, record: Mapping[str, Any]) -> None:
        """Log a test-sequence record: ``kind`` "step", "measurement" or "case" on ``/test/steps``,
        ``/test/measurements`` or ``/test/cases`` (channels created on first use)."""
        if kind not in TEST_TOPICS:
            raise LogError(f'{self._name}: test record kind must be one of {", ".join(TEST_TOPICS)}, got {kind!r}')
        chan = self._test_channels.get(kind)
        if chan is None:
            topic, title = TEST_TOPICS[kind]
            chan = self._test_channels[kind] = self._object_channel(topic, title, test_record_schema(kind),
                                                                    f"test {kind}s")
        elif self._closed:
            raise self._closed_error(f"test {kind}")
        self._put(chan, log_time_ns, _dumps(self._name, f"test {kind}", record), f"test {kind}")

    def event(self, log_time_ns: int, kind: str, text: str, **fields: Any) -> None:
        """Log an event on ``/rig/events``: ``kind`` e.g. "e2e", "timeout", "error", "info"."""
        if self._closed:
            raise self._closed_error(f"event {kind!r}")
        if not isinstance(kind, str) or not isinstance(text, str):
            raise LogError(f"{self._name}: event kind and text must be str, got {kind!r}, {text!r}")
        record: dict[str, Any] = {"kind": kind, "text": text}
        record.update(fields)
        self._put(
            self._events, log_time_ns, _dumps(self._name, f"event {kind}", record), f"event {kind}"
        )

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Add a Metadata record (string key/values), e.g. run id, operator, git revision."""
        if self._closed:
            raise self._closed_error(f"metadata {name!r}")
        if not isinstance(name, str):
            raise LogError(f"{self._name}: metadata name must be a str, got {name!r}")
        for key, value in data.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise LogError(
                    f"{self._name}: metadata {name!r} must map str to str, got {key!r}: {value!r}"
                )
        rec = pack_metadata(name, data)
        offset = self._pos
        try:
            self._write(rec)
        except OSError as exc:
            raise self._fail(f"metadata {name!r}", exc) from None
        self._metadata_index.append(pack_metadata_index(offset, len(rec), name))

    def add_attachment(
        self, name: str, data: bytes, *, media_type: str = "text/plain", log_time_ns: int = 0
    ) -> None:
        """Add a file (DBC, rig config, ...) as an Attachment record."""
        what = f"attachment {name!r}"
        if self._closed:
            raise self._closed_error(what)
        if not isinstance(name, str) or not isinstance(media_type, str):
            raise LogError(
                f"{self._name}: {what} name and media_type must be str, got {media_type!r}"
            )
        if not isinstance(data, bytes | bytearray | memoryview):
            raise LogError(f"{self._name}: {what} data must be bytes, got {type(data).__name__}")
        raw = bytes(data)
        try:
            rec = pack_attachment(log_time_ns, log_time_ns, name, media_type, raw)
        except struct.error:
            raise self._time_error(what, log_time_ns) from None
        offset = self._pos
        try:
            self._write(rec)
        except OSError as exc:
            raise self._fail(what, exc) from None
        self._attachment_index.append(
            pack_attachment_index(
                AttachmentIndex(
                    offset, len(rec), log_time_ns, log_time_ns, len(raw), name, media_type
                )
            )
        )

    def flush(self) -> None:
        """Write the chunk being built now (bounds what a SIGKILL can lose).

        The file is unbuffered: what was written is in the OS once a call returns.
        """
        if self._closed:
            raise self._closed_error("flush")
        self._finish_chunk()

    def close(self) -> None:
        """Write the last chunk, the summary and the footer, fsync and close the file.

        Safe to call twice, and a no-op (nothing raised) after a failed write or a
        failed ``__init__``. A failure here raises one LogError like a failed write.
        """
        if self._closed:
            return
        self._closed = True
        try:
            fd = self._fd
            try:
                if os.lseek(fd, 0, os.SEEK_CUR) != self._pos:
                    # a write was interrupted (Ctrl-C): cut its partial bytes
                    os.ftruncate(fd, self._pos)
                    os.lseek(fd, self._pos, os.SEEK_SET)
            except OSError as exc:
                raise self._fail("the end of the log", exc) from None
            self._finish_chunk()
            try:
                self._write_summary()
            except OSError as exc:
                raise self._fail("summary", exc) from None
            try:
                os.fsync(fd)
            except OSError as exc:
                self._failure = f"cannot finish log file: fsync: {_cause(exc)}"
                self._error = LogError(f"{self._name}: {self._failure}")
                raise self._error from None
        finally:
            with contextlib.suppress(OSError):
                self._close_fd()

    def __del__(self) -> None:
        # dropped without close(): release the file; it reads as a log that was not closed
        fd = getattr(self, "_fd", -1)
        if fd >= 0:
            self._fd = -1
            with contextlib.suppress(OSError):
                os.close(fd)

    def _write_summary(self) -> None:
        self._write(pack_data_end())
        summary_start = self._pos
        groups: list[tuple[int, list[bytes]]] = []
        groups.append((OP_SCHEMA, [rec for _, rec in self._schemas]))
        groups.append((OP_CHANNEL, list(self._channel_records)))
        totals = self._done[-1].totals if self._done else {}
        statistics = Statistics(
            message_count=sum(totals.values()),
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=len(self._attachment_index),
            metadata_count=len(self._metadata_index),
            chunk_count=len(self._done),
            message_start_time=min((c.start for c in self._done), default=0),
            message_end_time=max((c.end for c in self._done), default=0),
            channel_message_counts=dict(totals),
        )
        groups.append((OP_STATISTICS, [pack_statistics(statistics)]))
        chunk_indexes = [
            pack_chunk_index(
                ChunkIndex(
                    start=c.start,
                    end=c.end,
                    offset=c.offset,
                    length=c.length,
                    message_index_offsets=c.message_index_offsets,
                    message_index_length=c.message_index_length,
                    compression=self._compress_name,
                    compressed_size=c.compressed_size,
                    uncompressed_size=c.uncompressed_size,
                )
            )
            for c in self._done
        ]
        groups.append((OP_CHUNK_INDEX, chunk_indexes))
        groups.append((OP_ATTACHMENT_INDEX, list(self._attachment_index)))
        groups.append((OP_METADATA_INDEX, list(self._metadata_index)))
        parts: list[bytes] = []
        offsets_part: list[bytes] = []
        pos = summary_start
        for opcode, records in groups:
            if not records:
                continue
            length = sum(len(r) for r in records)
            offsets_part.append(pack_summary_offset(opcode, pos, length))
            parts.extend(records)
            pos += length
        summary_offset_start = pos
        parts.extend(offsets_part)
        summary = b"".join(parts)
        self._write(summary, pack_footer(summary_start, summary_offset_start, summary), MAGIC)


def _cause(exc: OSError) -> str:
    """An OSError as one line: ``No space left on device (errno 28)``."""
    if exc.strerror:
        return f"{exc.strerror} (errno {exc.errno})" if exc.errno else exc.strerror
    return str(exc).replace("\n", " ") or type(exc).__name__


def _hex(value: object) -> str:
    return f"0x{value:X}" if isinstance(value, int) else repr(value)


def _make_compressor(compression: str) -> Callable[[bytes | bytearray], bytes]:
    if compression == "zstd":
        import zstandard

        compressor = zstandard.ZstdCompressor(level=ZSTD_LEVEL, write_content_size=True)

        def zstd(data: bytes | bytearray) -> bytes:
            return compressor.compress(data)

        return zstd
    if compression == "lz4":
        import lz4.frame

        def lz4f(data: bytes | bytearray) -> bytes:
            out: bytes = lz4.frame.compress(bytes(data), store_size=True)
            return out

        return lz4f

    def none(data: bytes | bytearray) -> bytes:
        return bytes(data)

    return none


def _plain_or_error(name: str, what: str, value: Mapping[str, Any]) -> Any:
    try:
        return _plain(value)
    except TypeError as exc:
        raise LogError(f"{name}: {what} must be JSON-able, got a {exc} value") from None


def _dumps(name: str, what: str, value: Mapping[str, Any]) -> bytes:
    try:
        return _STRICT_JSON.encode(value).encode()
    except (TypeError, ValueError):
        pass
    return _STRICT_JSON.encode(_plain_or_error(name, what, value)).encode()


__all__ = ["COMPRESSIONS", "RunLogWriter"]
