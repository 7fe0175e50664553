"""MCAP run-log writer, built for the rig's 1 kHz loop thread.

One file per run, self-contained and readable by Foxglove: CAN frames, decoded signals,
node values, loop statistics and events as JSON messages with jsonschema schemas (see
:mod:`rig.log.schemas` for the channel layout), plus the DBC files / rig config as
attachments and run metadata.

Speed
    The MCAP records are serialised with the precompiled :mod:`struct` layouts and
    ``pack_*`` codecs of :mod:`rig.log.records` rather than through ``mcap.writer.Writer``
    (which builds a dataclass and several BytesIO writes per message). The loop's per-frame
    cost is ``frame_message`` (``McapSink.frame``) plus ``signals`` (``McapSink.signals``):

    * a frame's layout (id, length, flags, bus, message name, direction) is checked once and
      cached (at most :data:`FRAME_CACHE_SIZE` layouts) as a ``struct`` format holding its
      whole Message record but for the log times and the base64 (``binascii.b2a_base64``):
      then a frame costs one dict lookup, the base64 and one ``pack``;
    * a signals/node channel keeps, while its samples have one numeric layout (the same keys,
      int or float values), a bytes template with one ``%r`` per value, filled from an
      ``operator.itemgetter`` of its keys (so the keys come out in the channel's first order)
      and checked by stripping number characters from the result: a bool, NaN/inf, a str or a
      numpy scalar's repr leaves letters behind and takes the checked path (``null`` for
      non-finite floats), which is also the path of every other layout;
    * records are appended whole to a list (the commit); their offsets, channel ids and log
      times are read back from the 31-byte record heads in numpy columns when the chunk is
      written, not tracked per message.

    The output is byte for byte what the writer wrote before these paths existed (a test
    checks it against a golden hash) and plain MCAP: ``mcap.reader.make_reader`` reads it.

Chunks
    Messages are appended to an in-memory chunk; when it reaches ``chunk_size`` bytes
    (uncompressed) it is compressed, written together with its message indexes and the
    file is flushed to the OS. ``chunk_close_max_ns`` / ``chunk_close_total_ns`` record
    how long that takes (``bench/bench_log.py`` measures zstd vs lz4). Measured on the
    2-vCPU dev VM with CAN-frame JSON: a 512 KiB chunk closes in ~1.1 ms with zstd
    (level 1), ~0.9 ms with lz4, ~0.6 ms uncompressed; 128 KiB in ~0.35 ms at the same
    ratio (~26 bytes/frame on disk with zstd, ~44 with lz4, ~205 without).

Background
    By default that happens inside the calling thread, in the call that fills the chunk.
    ``background=True`` (what the rig's loop uses, :class:`rig.sinks.McapSink`) moves
    every write to the file after ``__init__`` to one thread of the writer's
    (``rig-log-writer``): the calling thread's share of a full chunk is handing its record
    list over; the worker joins, checksums, compresses (zstd and crc32 release the GIL)
    and writes it, and writes schemas, channels, metadata and attachments in the order
    they were given, so the file is byte for byte the one the calling thread would write.
    At most :data:`MAX_BACKLOG` chunks wait for it; beyond that the calling thread waits
    (a disk slower than the log holds the loop back, ``backlog_waits`` counts it, instead
    of the memory growing). A write failure in the worker stops the log as below; the
    calling thread's next call (or ``close()``) raises that LogError. ``counts``,
    ``chunk_count``, ``flush()`` and ``close()`` wait for the worker. A SIGKILL loses the
    chunks not written yet as well as the one being built (a few ms of records more).

Memory
    What the summary needs grows with the log: one Chunk Index record per chunk (~60 bytes +
    10 per channel in it). 1 kHz with ~10 frames and their signals a cycle writes ~26 chunks
    of 128 KiB a second, ~94 000 an hour (measured: 10 messages of 6 signals, ~200 bytes of
    Chunk Index each). Kept as Python objects, as before, that was ~2.6 KB a chunk: ~250 MB
    an hour. They are kept packed, up to :data:`INDEX_MEMORY` bytes in memory and the rest
    in an unnamed temporary file beside the log (~19 MB an hour on disk), copied into the
    summary at ``close()``; everything else the writer keeps is bounded (channels, names,
    frame layouts).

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

Not thread-safe: one thread (the loop) calls the writer; others must hand their data to it.
"""

from __future__ import annotations

import binascii
import contextlib
import errno
import functools
import itertools
import operator
import os
import queue
import stat
import struct
import tempfile
import threading
import time
import weakref
import zlib
from collections.abc import Callable, Iterator, Mapping
from json.encoder import encode_basestring
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, Final

from rig.errors import LogError

if TYPE_CHECKING:
    import can
from rig.log.payloads import (
    FRAME_FLAGS as _FLAGS,
)
from rig.log.payloads import (
    FRAME_HEAD as _FRAME_HEAD,
)
from rig.log.payloads import (
    FRAME_TAIL as _FRAME_TAIL,
)
from rig.log.payloads import (
    NUMBER_CHARS as _NUMBER_CHARS,
)
from rig.log.payloads import (
    ObjectEncoder,
    dumps,
    plain,
)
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
    PREFIX_SIZE,
    AttachmentIndex,
    ChunkIndex,
    Statistics,
    pack_attachment,
    pack_attachment_index,
    pack_channel,
    pack_chunk_head,
    pack_chunk_index,
    pack_data_end,
    pack_footer_crc,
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
#: chunks handed to the background worker and not written yet before the calling thread waits
MAX_BACKLOG: Final = 32
#: the background worker's stack [bytes]
WORKER_STACK_SIZE: Final = 1024 * 1024
FD_LENGTHS: Final = frozenset((0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64))

# the shared Message record layout, bound here for the hot path (frame, _put)
_MSG = MESSAGE_PREFIX
_MSG_FIXED: Final = MESSAGE_HEAD_SIZE  # bytes of a Message record body before its data
_B2A = binascii.b2a_base64

#: frame layouts kept (id, length, flags, channel, message, direction -> JSON pieces); frames
#: come from outside: a flood of distinct ids empties the cache instead of growing it
FRAME_CACHE_SIZE: Final = 4096
#: Chunk Index records kept in memory before they go to a temporary file (see _IndexStore)
INDEX_MEMORY: Final = 64 * 1024
_U64 = struct.Struct("<Q")
#: a Message record's head: prefix, channel id, sequence, log time, publish time
_RECORD_HEAD = operator.itemgetter(slice(0, PREFIX_SIZE + MESSAGE_HEAD_SIZE))
#: records whose heads the background worker cuts out between two releases of the GIL
_HEADS_SLICE: Final = 256
class _Channel(ObjectEncoder):
    """A registered channel: its id and topic, and its samples' JSON (:class:`ObjectEncoder`)."""

    __slots__ = ("id", "topic")

    def __init__(self, channel_id: int, topic: str) -> None:
        super().__init__()
        self.id = channel_id
        self.topic = topic


#: a checked frame layout (see RunLogWriter._frame_layout): its Message record but for the
#: log times and the base64: ``pack(OP_MESSAGE, length, channel_id, 0, t, t, head, b64,
#: tail)`` is the record, ``size`` its bytes, ``b64_length`` the base64 length of its data
_FrameLayout = tuple[Callable[..., bytes], bytes, bytes, int, int, int, int]
#: a channel's numeric layout for the hot paths: template, key count, getter, skeleton, id
_FastLayout = tuple[bytes, int, Callable[[Mapping[str, Any]], Any], bytes, int]


def _frame_layout(head: bytes, tail: bytes, n: int, channel_id: int) -> _FrameLayout:
    """(pack, head, tail, b64_length, length, size, channel id) of a frame of ``n`` bytes."""
    b64_length = 4 * ((n + 2) // 3)
    length = _MSG_FIXED + len(head) + b64_length + len(tail)
    pack = struct.Struct(f"<BQHIQQ{len(head)}s{b64_length}s{len(tail)}s").pack
    return (pack, head, tail, b64_length, length, PREFIX_SIZE + length, channel_id)


class _Summary:
    """What the summary needs of the chunks written so far; replaced as a whole (the commit).

    ``chunk`` is the record list of the last chunk committed (a chunk close interrupted
    after its commit is recognised by it); ``index_length`` the bytes of Chunk Index
    records in the store.
    """

    __slots__ = ("chunk", "count", "end", "index_length", "start", "totals")

    def __init__(
        self,
        count: int = 0,
        totals: dict[int, int] | None = None,
        start: int = MAX_TIME_NS,
        end: int = 0,
        index_length: int = 0,
        chunk: list[bytes] | None = None,
    ) -> None:
        self.count = count
        self.totals: dict[int, int] = {} if totals is None else totals
        self.start = start
        self.end = end
        self.index_length = index_length
        self.chunk = chunk


class _IndexStore:
    """The Chunk Index records kept for the summary, in bounded memory.

    They are the only part of a log that grows with its length in the writer (one record per
    chunk, ~60 bytes + 10 per channel in the chunk; see the module's Memory section). Up to
    :data:`INDEX_MEMORY` bytes stay in memory; beyond that they go to an unnamed temporary
    file beside the log (:func:`_temporary_fd`: gone when closed, or when the process dies)
    and the summary copies them from there. Where that file cannot be made or written (the
    log is not a regular file, a full disk) they stay in memory.

    ``put(at, record)`` writes at byte ``at``, the length committed so far (a retry after an
    interruption overwrites instead of duplicating); ``settle(committed)`` after the commit
    moves committed bytes to the file, never uncommitted ones.
    """

    def __init__(self, directory: Path | None) -> None:
        self._dir = directory
        self._fd = -1
        # (bytes in the file, the memory tail after them): replaced as a whole
        self._state: tuple[int, bytearray] = (0, bytearray())

    def put(self, at: int, record: bytes) -> None:
        in_file, mem = self._state
        del mem[at - in_file :]
        mem += record

    def settle(self, committed: int) -> None:
        in_file, mem = self._state
        n = committed - in_file
        if n < INDEX_MEMORY or self._dir is None:
            return
        try:
            if self._fd < 0:
                self._fd = _temporary_fd(self._dir)
            data = memoryview(bytes(mem[:n]))  # a copy: mem itself stays resizable
            done = 0
            while done < n:
                done += os.pwrite(self._fd, data[done:], in_file + done)
        except (OSError, ValueError):
            self._dir = None  # no temporary file: the records stay in memory from now on
            return
        self._state = (committed, mem[n:])

    def blocks(self, length: int, size: int = 1 << 20) -> Iterator[bytes]:
        """The first ``length`` bytes of the store, in blocks of at most ``size``."""
        in_file, mem = self._state
        at = 0
        while at < min(length, in_file):
            block = os.pread(self._fd, min(size, min(length, in_file) - at), at)
            if not block:
                raise OSError(errno.EIO, "temporary chunk index file ended early")
            at += len(block)
            yield block
        if length > in_file:
            yield bytes(mem[: length - in_file])

    @property
    def in_memory(self) -> int:
        """Bytes of Chunk Index records held in memory."""
        return len(self._state[1])

    def close(self) -> None:
        fd, self._fd = self._fd, -1
        if fd >= 0:
            with contextlib.suppress(OSError):
                os.close(fd)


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
        background: bool = False,
    ) -> None:
        self.path = Path(path)
        self._name = str(path)
        # closed until the file is open and its head written: close() of a writer whose
        # __init__ failed has nothing to do
        self._closed = True
        self._fd = -1
        self._error: LogError | None = None
        self._failure = ""
        # background: the thread that writes the file after __init__ (see "Background" in the
        # module's docstring); None: every write happens in the calling thread
        self._worker: threading.Thread | None = None
        self._jobs: queue.SimpleQueue[Callable[[], None] | threading.Event | None] = queue.SimpleQueue()
        self._unreported: LogError | None = None  # the worker's failure, until a call raises it
        self._sealed: list[bytes] | None = None  # a chunk handed over (or about to be)
        self._chunks_sealed = 0  # written by the calling thread only
        self._chunks_done = 0  # written by the worker only
        self.backlog_waits = 0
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
        # a Message record's head as a packed numpy record (31 bytes)
        self._head_dtype = numpy.dtype(
            [("opcode", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"),
             ("log_time", "<u8"), ("publish_time", "<u8")]
        )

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
        # frame layout -> its _FrameLayout, see frame(); and the classic data frames among
        # them by a shorter key (id, length, bus, message, direction, extended), the loop's
        self._frame_cache: dict[tuple[Any, ...], _FrameLayout] = {}
        self._classic_cache: dict[tuple[Any, ...], _FrameLayout] = {}
        self._summary = _Summary()
        self._index = _IndexStore(None)
        self.chunk_close_max_ns = 0
        self.chunk_close_total_ns = 0

        # the chunk being built: its whole Message records (appending one is the commit: a
        # Ctrl-C never leaves half a record) and the bytes left before it is full (may lag
        # one record behind after a Ctrl-C: it only decides when the chunk is written)
        self._records: list[bytes] = []
        self._room = chunk_size
        # message/node name -> its channel's _FastLayout while it has one; emptied (with the
        # frame cache) when the writer closes, so the hot paths need no closed check
        self._signals_fast: dict[str, _FastLayout] = {}
        self._nodes_fast: dict[str, _FastLayout] = {}
        try:
            # unbuffered: every record reaches the OS whole or is cut off (see _write)
            self._fd = os.open(
                self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_BINARY", 0), 0o666
            )
        except OSError as exc:
            raise LogError(f"{self._name}: cannot create log file: {_cause(exc)}") from None
        with contextlib.suppress(OSError):
            if stat.S_ISREG(os.fstat(self._fd).st_mode):
                # the chunk indexes of a long run go to a temporary file beside the log
                self._index = _IndexStore(self.path.parent)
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
        if background:
            self._worker = threading.Thread(
                target=_work, args=(self._jobs, weakref.ref(self)), name="rig-log-writer",
                daemon=True,
            )
            # a small stack: under mlockall (realtime) a thread's whole stack is locked in RAM
            # (8 MiB by default); the worker's calls are shallow (zstd's work memory is its heap)
            previous = threading.stack_size(WORKER_STACK_SIZE)
            try:
                self._worker.start()
            finally:
                threading.stack_size(previous)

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
    def thread_native_id(self) -> int | None:
        """The kernel's thread id of the background worker while it runs, else None."""
        worker = self._worker
        return worker.native_id if worker is not None and worker.is_alive() else None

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
        done = self._summary.totals
        self._closed = True
        self._drop_fast()
        with contextlib.suppress(OSError):
            self._close_fd()
        self._failure = f"cannot write {what}: {_cause(exc)}"
        self._error = LogError(
            f"{self._name}: {self._failure}; the log stopped there: the file {where} "
            f"({sum(done.values())} message(s) readable, no summary)"
        )
        return self._error

    def _drop_fast(self) -> None:
        """Closed: the hot paths find no layout and take the checked path (which raises)."""
        self._frame_cache.clear()
        self._classic_cache.clear()
        self._signals_fast.clear()
        self._nodes_fast.clear()

    def _close_fd(self) -> None:
        self._index.close()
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
        unreported, self._unreported = self._unreported, None
        if unreported is not None:  # the background worker's failure: this call reports it
            return unreported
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
        self._emit_record(rec, f"schema {name!r}")
        self._schemas.append((schema_id, rec))
        return schema_id

    def _add_channel(
        self, topic: str, schema_id: int, metadata: Mapping[str, str] | None = None
    ) -> _Channel:
        channel_id = len(self._channels) + 1
        if channel_id > 0xFFFF:
            raise LogError(f"{self._name}: too many channels (limit 65535) for topic {topic!r}")
        rec = pack_channel(channel_id, schema_id, topic, MESSAGE_ENCODING, metadata or {})
        self._emit_record(rec, f"channel {topic!r}")
        channel = _Channel(channel_id, topic)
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

    def _emit_record(self, record: bytes, what: str) -> None:
        """Write a record outside the chunks now (an OSError for the caller to map), or, with
        the background worker, as its next job (in order with the chunks: a channel's record
        reaches the file before the chunk holding its first message)."""
        if self._worker is None:
            self._write(record)
        else:
            self._jobs.put(functools.partial(self._write_job, record, what))

    def _write_job(self, record: bytes, what: str) -> None:
        try:
            self._write(record)
        except OSError as exc:
            raise self._fail(what, exc) from None

    def _run(self, job: Callable[[], None]) -> None:
        """A write that raises LogError: now, or as the background worker's next job."""
        if self._worker is None:
            job()
        else:
            self._jobs.put(job)

    def _drain(self) -> None:
        """Wait until the background worker has done every job handed to it (no-op without)."""
        worker = self._worker
        if worker is not None and worker.is_alive():
            done = threading.Event()
            self._jobs.put(done)
            while not done.wait(0.1) and worker.is_alive():
                pass

    def _put(self, channel: _Channel, log_time_ns: int, payload: bytes, what: str) -> None:
        """Append one Message record to the current chunk (one-step commit)."""
        try:
            record = (
                _MSG.pack(
                    OP_MESSAGE, _MSG_FIXED + len(payload), channel.id, 0, log_time_ns, log_time_ns
                )
                + payload
            )
        except struct.error:
            raise self._time_error(what, log_time_ns) from None
        self._records.append(record)
        self._room -= len(record)
        if self._room <= 0:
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

    def _committed(self, records: list[bytes]) -> tuple[bytes, Any, Any, Any] | None:
        """The chunk as one buffer, and per record its offset, channel id and log time.

        None for a chunk without records. Nothing is tracked per record on the hot paths:
        the records' 31-byte heads (prefix, channel id, sequence, log and publish time) are
        cut out in one C-level pass and read as numpy columns.
        """
        records = list(records)  # a snapshot: what is in the list is whole records
        if not records:
            return None
        np = self._np
        if self._worker is None:
            heads = np.frombuffer(b"".join(map(_RECORD_HEAD, records)), dtype=self._head_dtype)
        else:  # the worker lets the loop have the GIL between slices (each ~30 us)
            parts = []
            for at in range(0, len(records), _HEADS_SLICE):
                parts.append(b"".join(map(_RECORD_HEAD, records[at : at + _HEADS_SLICE])))
                time.sleep(0)
            heads = np.frombuffer(b"".join(parts), dtype=self._head_dtype)
        offs = np.zeros(len(records), dtype=np.uint64)
        np.cumsum(heads["length"][:-1] + PREFIX_SIZE, out=offs[1:])
        return b"".join(records), offs, heads["channel"], heads["log_time"]

    def _new_chunk(self) -> None:
        self._records = []
        self._room = self.chunk_size

    def _finish_chunk(self) -> None:
        """Compress and write the current chunk with its message indexes, then flush; with the
        background worker, hand the chunk over and start a new one."""
        chunk = self._records
        if self._worker is not None:
            self._seal(chunk)
            return
        if self._summary.chunk is chunk:  # interrupted right after the commit
            self._new_chunk()
            return
        self._write_chunk(chunk)
        self._new_chunk()
        self._index.settle(self._summary.index_length)

    def _seal(self, chunk: list[bytes]) -> None:
        """Hand ``chunk`` to the background worker (the calling thread's share of a chunk).

        No call between taking the records and the new chunk (a KeyboardInterrupt comes at a
        call): ``_sealed`` holds a chunk whose hand-over was interrupted, and ``close()`` hands
        it over again (the worker writes a chunk once, see ``_chunk_job``). Waits while
        :data:`MAX_BACKLOG` chunks are not written yet (a disk slower than the log: the loop
        is held back, counted in ``backlog_waits``, rather than the memory growing)."""
        if self._closed:
            raise self._closed_error("chunk")
        if not chunk:
            return
        self._sealed = chunk
        self._records = []
        self._room = self.chunk_size
        self._jobs.put(functools.partial(self._chunk_job, chunk))
        self._chunks_sealed += 1
        self._sealed = None
        if self._chunks_sealed - self._chunks_done > MAX_BACKLOG:
            self.backlog_waits += 1
            self._drain()

    def _chunk_job(self, chunk: list[bytes]) -> None:
        """The background worker's chunk: written once, its index moved to the store."""
        try:
            if self._summary.chunk is not chunk:
                self._write_chunk(chunk)
                self._index.settle(self._summary.index_length)
        finally:
            self._chunks_done += 1

    def _write_chunk(self, chunk: list[bytes]) -> None:
        """Compress and write ``chunk`` with its message indexes; commit it to the summary."""
        summary = self._summary
        t0 = time.perf_counter_ns()
        committed = self._committed(chunk)
        if committed is None:
            return
        buf, offs, cids, times = committed
        np = self._np
        crc = zlib.crc32(buf)
        compressed = self._compress(buf)
        start, end = int(times.min()), int(times.max())
        chunk_head = pack_chunk_head(
            start, end, len(buf), crc, self._compress_name, len(compressed)
        )
        chunk_offset = self._pos
        length = len(chunk_head) + len(compressed)
        pos = chunk_offset + length
        # per channel, in channel id order, its (log_time, offset) pairs in write order
        order = np.argsort(cids, kind="stable")
        pairs = np.empty((len(order), 2), dtype="<u8")
        pairs[:, 0] = times[order]
        pairs[:, 1] = offs[order]
        by_channel = cids[order]
        bounds = [0, *(np.flatnonzero(by_channel[1:] != by_channel[:-1]) + 1).tolist(), len(order)]
        totals = dict(summary.totals)
        index_offsets: dict[int, int] = {}
        index_records: list[bytes] = []
        for a, b in itertools.pairwise(bounds):
            cid = int(by_channel[a])
            n = b - a
            rec = pack_message_index_head(cid, 16 * n)
            index_offsets[cid] = pos
            index_records.append(rec)
            index_records.append(pairs[a:b].tobytes())
            pos += len(rec) + 16 * n
            totals[cid] = totals.get(cid, 0) + n
        try:
            self._write(chunk_head, compressed, *index_records)
        except OSError as exc:
            raise self._fail(f"chunk at byte {chunk_offset}", exc) from None
        index = pack_chunk_index(
            ChunkIndex(
                start=start,
                end=end,
                offset=chunk_offset,
                length=length,
                message_index_offsets=index_offsets,
                message_index_length=pos - chunk_offset - length,
                compression=self._compress_name,
                compressed_size=len(compressed),
                uncompressed_size=len(buf),
            )
        )
        self._index.put(summary.index_length, index)
        self._summary = _Summary(  # commit
            summary.count + 1,
            totals,
            min(summary.start, start),
            max(summary.end, end),
            summary.index_length + len(index),
            chunk,
        )
        dt = time.perf_counter_ns() - t0
        self.chunk_close_total_ns += dt
        if dt > self.chunk_close_max_ns:
            self.chunk_close_max_ns = dt

    # ------------------------------------------------------------------ public API
    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far per topic (including the chunk being built)."""
        self._drain()
        totals = dict(self._summary.totals)
        chunk = self._records
        committed = self._committed(chunk) if self._summary.chunk is not chunk else None
        if committed is not None:
            cids = committed[2]
            for cid, n in enumerate(self._np.bincount(cids).tolist()):
                if n:
                    totals[cid] = totals.get(cid, 0) + n
        return {channel.topic: totals.get(channel.id, 0) for channel in self._channels}

    @property
    def chunk_count(self) -> int:
        """Chunks written to the file so far."""
        self._drain()
        return self._summary.count

    @property
    def index_bytes_in_memory(self) -> int:
        """Bytes of the summary's chunk indexes held in memory (at most about
        :data:`INDEX_MEMORY` while the temporary file beside the log can be written)."""
        self._drain()
        return self._index.in_memory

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
        A frame of a layout seen before (id, length, flags, channel, message, direction) takes
        its checked JSON pieces from a cache; a new layout is checked first.
        """
        try:
            entry = self._frame_cache.get(
                (arbitration_id, len(data), channel, message, direction, is_extended, is_fd,
                 is_error, is_remote, bitrate_switch, error_state_indicator)
            )
        except TypeError:  # no len(), unhashable: the checks say what is wrong
            entry = None
        if entry is None or dlc is not None:
            entry = self._frame_layout(
                direction, arbitration_id, data, is_extended, is_fd, is_error, is_remote,
                bitrate_switch, error_state_indicator, dlc, channel, message,
            )
        pack, head, tail, b64_length, length, size, cid = entry
        try:
            b64 = _B2A(data, newline=False)
        except TypeError:
            raise self._data_error(arbitration_id, data) from None
        if len(b64) != b64_length:  # a buffer whose len() is not its bytes
            data = bytes(data)
            b64 = _B2A(data, newline=False)
            pack, head, tail, b64_length, length, size, cid = self._frame_layout(
                direction, arbitration_id, data, is_extended, is_fd, is_error, is_remote,
                bitrate_switch, error_state_indicator, dlc, channel, message, cache=False,
            )
        # inlined _put
        try:
            record = pack(OP_MESSAGE, length, cid, 0, log_time_ns, log_time_ns, head, b64, tail)
        except struct.error:
            raise self._time_error("frame", log_time_ns) from None
        self._records.append(record)
        self._room -= size
        if self._room <= 0:
            self._finish_chunk()

    def frame_message(
        self,
        log_time_ns: int,
        direction: str,
        frame: can.Message,
        channel: str = "can0",
        message: str | None = None,
    ) -> None:
        """Log one ``can.Message`` as :meth:`frame` does (``dlc`` taken for remote frames only).

        The loop's hot path (``McapSink.frame`` is this method): a frame of a layout seen
        before costs one cache lookup, the base64 and the record.
        """
        try:
            data = frame.data
            if (
                frame.is_fd
                or frame.is_error_frame
                or frame.is_remote_frame
                or frame.bitrate_switch
                or frame.error_state_indicator
            ):
                entry = self._frame_cache.get(
                    (frame.arbitration_id, len(data), channel, message, direction,
                     frame.is_extended_id, frame.is_fd, frame.is_error_frame,
                     frame.is_remote_frame, frame.bitrate_switch, frame.error_state_indicator)
                )
            else:  # a classic data frame: the shorter key
                entry = self._classic_cache.get(
                    (frame.arbitration_id, len(data), channel, message, direction,
                     frame.is_extended_id)
                )
        except (AttributeError, TypeError):
            entry = None
        if entry is None:  # a new layout, or closed
            self._frame_of(log_time_ns, direction, frame, channel, message)
            return
        pack, head, tail, b64_length, length, size, cid = entry
        try:
            b64 = _B2A(data, newline=False)
        except TypeError:
            b64 = b""
        if len(b64) != b64_length:  # not bytes, or a buffer whose len() is not its bytes
            self._frame_of(log_time_ns, direction, frame, channel, message)
            return
        try:
            record = pack(OP_MESSAGE, length, cid, 0, log_time_ns, log_time_ns, head, b64, tail)
        except struct.error:
            raise self._time_error("frame", log_time_ns) from None
        self._records.append(record)
        self._room -= size
        if self._room <= 0:
            self._finish_chunk()

    def _frame_of(
        self, log_time_ns: int, direction: str, frame: Any, channel: str, message: str | None
    ) -> None:
        """:meth:`frame` with the fields of a ``can.Message`` (one LogError if it is none)."""
        try:
            remote = frame.is_remote_frame
            fields = {
                "is_extended": frame.is_extended_id,
                "is_fd": frame.is_fd,
                "is_error": frame.is_error_frame,
                "is_remote": remote,
                "bitrate_switch": frame.bitrate_switch,
                "error_state_indicator": frame.error_state_indicator,
                "dlc": frame.dlc if remote else None,
            }
            arbitration_id, data = frame.arbitration_id, frame.data
        except AttributeError:
            raise LogError(
                f"{self._name}: a frame must be a can.Message, got {type(frame).__name__}"
            ) from None
        self.frame(
            log_time_ns, direction, arbitration_id, data, channel=channel, message=message, **fields
        )

    def _data_error(self, arbitration_id: object, data: object) -> LogError:
        return LogError(
            f"{self._name}: frame {_hex(arbitration_id)} data must be bytes, got {type(data).__name__}"
        )

    def _frame_layout(
        self,
        direction: str,
        arbitration_id: int,
        data: bytes,
        is_extended: bool,
        is_fd: bool,
        is_error: bool,
        is_remote: bool,
        bitrate_switch: bool,
        error_state_indicator: bool,
        dlc: int | None,
        channel: str,
        message: str | None,
        cache: bool = True,
    ) -> _FrameLayout:
        """Check a frame's fields: its :class:`_FrameLayout`.

        Cached for the next frame of the same layout (not for remote frames: their dlc).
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
            raise self._data_error(arbitration_id, data) from None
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
        try:
            in_range = 0 <= arbitration_id <= limit
        except TypeError:
            in_range = False
        if not in_range:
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
            head = _FRAME_HEAD % (bus, arbitration_id, flags, dlc)
        except TypeError:
            raise LogError(
                f"{self._name}: frame {_hex(arbitration_id)} needs an int id, bytes data and "
                f"str channel/message, got {type(arbitration_id).__name__}, "
                f"{type(data).__name__}, {type(channel).__name__}, {type(message).__name__}"
            ) from None
        entry = _frame_layout(head, _FRAME_TAIL % name, n, chan.id)
        if cache and not is_remote:
            layouts, classic = self._frame_cache, self._classic_cache
            if len(layouts) >= FRAME_CACHE_SIZE:
                layouts.clear()
                classic.clear()
            layouts[
                (arbitration_id, n, channel, message, direction, is_extended, is_fd, is_error,
                 is_remote, bitrate_switch, error_state_indicator)
            ] = entry
            if not (is_fd or is_error or bitrate_switch or error_state_indicator):
                classic[(arbitration_id, n, channel, message, direction, is_extended)] = entry
        return entry

    def signals(
        self, log_time_ns: int, message: str, values: Mapping[str, float | int | str]
    ) -> None:
        """Log one decoded instance of ``message`` on ``/signals/<message>``.

        The channel and its schema (signal names as number/string fields) are created on
        the first call for that message. Non-finite floats are stored as null. While the
        values keep one numeric layout (see ``_Channel``) this is the loop's hot path: one
        ``%`` format of a pre-built template, checked, and the record.
        """
        try:
            template, n, getter, skeleton, cid = self._signals_fast[message]
            if len(values) != n:
                raise KeyError
            payload = template % getter(values)
            if payload.translate(None, _NUMBER_CHARS) != skeleton:
                raise KeyError  # a bool, NaN/inf, a str, a numpy repr ...: not a JSON number
        except Exception:  # no numeric layout (yet), closed, not a Mapping ...: _keyed says
            self._keyed(self._signals, self._signals_fast, log_time_ns, message, values,
                        TOPIC_SIGNALS_PREFIX, SCHEMA_SIGNALS_PREFIX, signals_schema, "signals of",
                        "number/str")
            return
        try:
            record = (
                _MSG.pack(OP_MESSAGE, _MSG_FIXED + len(payload), cid, 0, log_time_ns, log_time_ns)
                + payload
            )
        except struct.error:
            raise self._time_error(f"signals of {message}", log_time_ns) from None
        self._records.append(record)
        self._room -= len(record)
        if self._room <= 0:
            self._finish_chunk()

    def node(
        self, log_time_ns: int, node: str, values: Mapping[str, float | int | str | bool]
    ) -> None:
        """Log one sample of a node's outputs/state on ``/nodes/<node>``."""
        self._keyed(self._nodes, self._nodes_fast, log_time_ns, node, values, TOPIC_NODES_PREFIX,
                    SCHEMA_NODE_PREFIX, node_schema, "node", "bool/number/str")

    def _keyed(self, channels: dict[str, Any], fast: dict[str, _FastLayout], log_time_ns: int,
               name: str, values: Mapping[str, Any], topic_prefix: str, schema_prefix: str,
               make_schema: Any, what: str, kinds: str) -> None:
        """One JSON object on ``<topic_prefix><name>``, its channel created on first use.

        Keeps ``fast[name]`` the channel's numeric layout while it has one (signals())."""
        try:
            chan = channels.get(name)
        except TypeError:  # unhashable: not a str
            chan = None
        if chan is None:
            if not isinstance(name, str) or not name:
                raise LogError(f"{self._name}: {what} name must be a non-empty str, got {name!r}")
            chan = channels[name] = self._object_channel(
                topic_prefix + name, schema_prefix + name, make_schema(name, values), f"{what} {name}"
            )
        elif self._closed:
            raise self._closed_error(f"{what} {name}")
        try:
            payload = chan.fast(values) or chan.encode(values)
        except (TypeError, AttributeError) as exc:
            raise LogError(
                f"{self._name}: {what} {name} values must map str to {kinds}, got a {exc}"
            ) from None
        self._put(chan, log_time_ns, payload, f"{what} {name}")
        if chan.template is not None:
            fast[name] = (chan.template, chan.n, chan.getter, chan.skeleton, chan.id)
        else:
            fast.pop(name, None)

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
            raise LogError(
                f"{self._name}: test record kind must be one of {', '.join(TEST_TOPICS)}, "
                f"got {kind!r}"
            )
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
        self._run(functools.partial(self._metadata_job, name, pack_metadata(name, data)))

    def _metadata_job(self, name: str, rec: bytes) -> None:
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
        index = AttachmentIndex(0, len(rec), log_time_ns, log_time_ns, len(raw), name, media_type)
        self._run(functools.partial(self._attachment_job, what, rec, index))

    def _attachment_job(self, what: str, rec: bytes, index: AttachmentIndex) -> None:
        offset = self._pos
        try:
            self._write(rec)
        except OSError as exc:
            raise self._fail(what, exc) from None
        index.offset = offset
        self._attachment_index.append(pack_attachment_index(index))

    def flush(self) -> None:
        """Write the chunk being built now (bounds what a SIGKILL can lose).

        The file is unbuffered: what was written is in the OS once a call returns (with the
        background worker: once it has written the chunk; this call waits for it).
        """
        if self._closed:
            raise self._closed_error("flush")
        self._finish_chunk()
        self._drain()
        if self._unreported is not None:
            raise self._closed_error("flush")

    def close(self) -> None:
        """Write the last chunk, the summary and the footer, fsync and close the file.

        Safe to call twice, and a no-op (nothing raised) after a failed write or a
        failed ``__init__``. A failure here raises one LogError like a failed write; so does
        a failure of the background worker that no call has raised yet.
        """
        if self._closed:
            self._stop_worker()
            if self._unreported is not None:
                raise self._closed_error("the end of the log")
            return
        self._closed = True
        self._drop_fast()
        if self._worker is not None:
            if self._sealed is not None:  # a hand-over that was interrupted
                self._jobs.put(functools.partial(self._chunk_job, self._sealed))
            self._jobs.put(functools.partial(self._chunk_job, self._records))
            self._stop_worker()
            if self._error is not None:  # the worker failed: the file is cut and closed
                if self._unreported is not None:
                    raise self._closed_error("the end of the log")
                return
        try:
            fd = self._fd
            try:
                if os.lseek(fd, 0, os.SEEK_CUR) != self._pos:
                    # a write was interrupted (Ctrl-C): cut its partial bytes
                    os.ftruncate(fd, self._pos)
                    os.lseek(fd, self._pos, os.SEEK_SET)
            except OSError as exc:
                raise self._fail("the end of the log", exc) from None
            if self._worker is None:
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

    def _stop_worker(self) -> None:
        """Let the background worker do what it was given, then end it. A Ctrl-C while this
        waits does not leave the log unfinished: it is raised once the worker is done."""
        worker = self._worker
        if worker is None:
            return
        self._jobs.put(None)
        interrupted = False
        while worker.is_alive():
            try:
                worker.join()
            except KeyboardInterrupt:
                interrupted = True
        if interrupted:
            raise KeyboardInterrupt

    def __del__(self) -> None:
        # dropped without close(): release the files; it reads as a log that was not closed
        jobs = getattr(self, "_jobs", None)
        if jobs is not None:
            jobs.put(None)  # the background worker (holding no reference to self) ends
        index = getattr(self, "_index", None)
        if index is not None:
            index.close()
        fd = getattr(self, "_fd", -1)
        if fd >= 0:
            self._fd = -1
            with contextlib.suppress(OSError):
                os.close(fd)

    def _write_summary(self) -> None:
        self._write(pack_data_end())
        summary_start = self._pos
        done = self._summary
        totals = done.totals
        statistics = Statistics(
            message_count=sum(totals.values()),
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=len(self._attachment_index),
            metadata_count=len(self._metadata_index),
            chunk_count=done.count,
            message_start_time=done.start if done.count else 0,
            message_end_time=done.end,
            channel_message_counts=dict(totals),
        )
        # (opcode, bytes of the group, its blocks); the chunk indexes come from the store
        groups: list[tuple[int, int, Iterator[bytes] | list[bytes]]] = []
        for opcode, records in (
            (OP_SCHEMA, [rec for _, rec in self._schemas]),
            (OP_CHANNEL, list(self._channel_records)),
            (OP_STATISTICS, [pack_statistics(statistics)]),
        ):
            groups.append((opcode, sum(map(len, records)), records))
        groups.append((OP_CHUNK_INDEX, done.index_length, self._index.blocks(done.index_length)))
        for opcode, records in (
            (OP_ATTACHMENT_INDEX, list(self._attachment_index)),
            (OP_METADATA_INDEX, list(self._metadata_index)),
        ):
            groups.append((opcode, sum(map(len, records)), records))
        offsets_part: list[bytes] = []
        pos = summary_start
        for opcode, length, _ in groups:
            if length:
                offsets_part.append(pack_summary_offset(opcode, pos, length))
                pos += length
        summary_offset_start = pos

        def blocks() -> Iterator[bytes]:
            for _, length, parts in groups:
                if length:
                    yield from parts
            yield from offsets_part

        crc = 0
        pending: list[bytes] = []
        size = 0
        written = 0
        for block in blocks():  # written in ~1 MiB writes; _pos moves only when all are
            crc = zlib.crc32(block, crc)
            pending.append(block)
            size += len(block)
            if size >= 1 << 20:
                written += self._write_raw(b"".join(pending))
                pending, size = [], 0
        pending.append(pack_footer_crc(summary_start, summary_offset_start, crc))
        pending.append(MAGIC)
        written += self._write_raw(b"".join(pending))
        self._pos += written

    def _write_raw(self, data: bytes) -> int:
        """Write all of ``data`` at the file's position without moving ``_pos``; its length."""
        view = memoryview(data)
        fd = self._fd
        done = 0
        while done < len(view):
            done += os.write(fd, view[done:])
        return done


def _work(
    jobs: queue.SimpleQueue[Callable[[], None] | threading.Event | None],
    owner: weakref.ref[RunLogWriter],
) -> None:
    """The background worker's thread: run the writer's jobs in order until ``None``.

    After a failure the writer is closed and the remaining jobs are dropped (drain events are
    still set). Holds the writer only while a job runs, so a writer dropped without
    ``close()`` is collected and its ``__del__`` ends this thread."""
    while True:
        job = jobs.get()
        if job is None:
            return
        if isinstance(job, threading.Event):
            job.set()
            continue
        writer = owner()
        if writer is None:
            return
        try:
            if writer._error is None:
                job()
        except LogError as exc:
            writer._unreported = exc
        except BaseException as exc:  # not an OSError (those are LogErrors): a bug, or memory
            writer._unreported = writer._fail("a chunk", OSError(errno.EIO, f"{type(exc).__name__}: {exc}"))
        finally:
            del writer, job


def _temporary_fd(directory: Path) -> int:
    """An unnamed read/write file in ``directory`` (O_TMPFILE, else made and unlinked)."""
    flag = getattr(os, "O_TMPFILE", 0)
    if flag:
        try:
            return os.open(directory, flag | os.O_RDWR, 0o600)
        except OSError:
            pass  # a filesystem without O_TMPFILE
    fd, name = tempfile.mkstemp(prefix=".rig-chunk-index-", dir=directory)
    try:
        os.unlink(name)
    except OSError:
        os.close(fd)
        raise
    return fd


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
        return plain(value)
    except TypeError as exc:
        raise LogError(f"{name}: {what} must be JSON-able, got a {exc} value") from None


def _dumps(name: str, what: str, value: Mapping[str, Any]) -> bytes:
    try:
        return dumps(value)
    except TypeError as exc:
        raise LogError(f"{name}: {what} must be JSON-able, got a {exc} value") from None


__all__ = ["COMPRESSIONS", "RunLogWriter"]
