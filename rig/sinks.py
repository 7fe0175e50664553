"""Output sinks: where a run's records go (python-can's ``Listener`` is the model).

:class:`rig.loop.Rig` holds a list of sinks and calls, from the loop thread, :meth:`Sink.start` once
(what the run is), then per record :meth:`Sink.frame`, :meth:`Sink.signals`, :meth:`Sink.node`,
:meth:`Sink.stats`, :meth:`Sink.event`, before each cycle :meth:`Sink.idle` with the time the loop
has to spare, then :meth:`Sink.end` with the final statistics and :meth:`Sink.close`. Every hook is
a no-op on the base class, so a sink overrides only what it needs.
A sink must not block: the loop waits for it. Times are log times, integer ns since the Unix epoch
(virtual time: the epoch of the run's start plus schedule time).

The MCAP writer is one sink (:class:`McapSink`); :class:`MemorySink` keeps every record in memory
(tests, runners).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

from rig.log.writer import RunLogWriter
from rig.realtime import HelperThread

#: 128 KiB chunks: closing one (compress + write) costs ~0.3 ms in the loop thread, against ~1.3 ms
#: for 512 KiB, for a file only 2 % larger (bench/bench_log.py).
LOG_CHUNK_SIZE = 128 * 1024


@dataclass(frozen=True)
class PortInfo:
    """A node port as logged: ``direction`` "input"/"output", unit, bound signal ("" if unbound)."""

    direction: str
    unit: str
    signal: str


@dataclass(frozen=True)
class NodeInfo:
    """A node of the run: its model, parameter table (name, value, unit, source) and ports;
    ``sample``: its outputs and states before the first step (what ``/nodes/<node>`` carries), empty
    for a node whose samples are not logged."""

    name: str
    model: str
    params: tuple[tuple[str, Any, str, str], ...]
    ports: Mapping[str, PortInfo]
    sample: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RunInfo:
    """What a run is, given to :meth:`Sink.start`: enough to read its log without the config."""

    name: str
    config_path: Path
    config_text: str
    roles: tuple[str, ...]
    clock: str
    period_ns: int
    versions: Mapping[str, str]
    dbc_files: Mapping[str, bytes]  # file name -> content
    role_summary: Mapping[str, Mapping[str, list[str]]]
    nodes: tuple[NodeInfo, ...]
    #: the messages whose decoded signals the run gives to sinks (``/signals/<Message>``): name ->
    #: signal names in DBC order (a gateway may forward more: those come on first use)
    signals: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    #: the shape of a ``/rig/stats`` window (the values of an empty one)
    stats_sample: Mapping[str, Any] = field(default_factory=dict)


class Sink:
    """Base of output sinks; every hook is a no-op. ``close()`` must be safe twice."""

    def start(self, info: RunInfo) -> None:
        """The run is built; nothing has been sent yet."""

    def frame(self, log_ns: int, direction: str, frame: can.Message, channel: str, message: str) -> None:
        """A CAN frame sent ("tx") or received ("rx") on ``channel`` (the role); ``message`` its DBC name or ""."""

    def signals(self, log_ns: int, message: str, values: Mapping[str, float | int | str]) -> None:
        """Decoded signals of one instance of ``message`` (as sent, or as received from outside)."""

    def node(self, log_ns: int, node: str, values: Mapping[str, float | int | str | bool]) -> None:
        """A sample of a node's outputs and states."""

    def stats(self, log_ns: int, stats: Mapping[str, Any]) -> None:
        """Loop statistics of the last window."""

    def event(self, log_ns: int, kind: str, text: str, fields: Mapping[str, Any]) -> None:
        """Something happened: ``kind`` e.g. "timeout", "e2e", "fault", "fault_end", "stop"."""

    def test_record(self, log_ns: int, kind: str, record: Mapping[str, Any]) -> None:
        """A test-sequence record (:mod:`rig.sequence`): ``kind`` "step", "measurement" or "case"."""

    def attachment(self, name: str, data: bytes, media_type: str) -> None:
        """A file that belongs to the run (e.g. the sequence it ran)."""

    def idle(self, budget_ns: int | None) -> None:
        """The loop has nothing to do for ``budget_ns`` [ns] (on the wall clock: until its next cycle,
        less :data:`rig.loop.IDLE_MARGIN_NS`; ``None`` in virtual time: no deadline). Work that can
        wait (the live stream's encoding and sending) is done here, in the loop's own thread, and
        returns within the budget: no second thread competes with the loop for the GIL. Called
        before every cycle, only for sinks that override it."""

    def end(self, log_ns: int, summary: Mapping[str, Any]) -> None:
        """The run is over: its final statistics (``stopped_by`` says why it ended)."""

    def close(self) -> None:
        """Release what the sink holds."""

    def threads(self) -> Sequence[HelperThread]:
        """The threads the sink runs beside the loop (a realtime loop raises them to SCHED_FIFO
        one below its own priority: :meth:`rig.realtime.RealtimeSession.enter`)."""
        return ()

    def __enter__(self) -> Sink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class McapSink(Sink):
    """Writes the run to an MCAP file (:class:`rig.log.writer.RunLogWriter`)."""

    def __init__(self, path: str | Path, *, compression: str = "zstd", chunk_size: int = LOG_CHUNK_SIZE,
                 background: bool = True) -> None:
        self.path = Path(path)
        # background: the file is written by the writer's thread, not the loop's (a full chunk
        # costs the loop its hand-over; bench/bench_rt.py compares both)
        self.writer = RunLogWriter(self.path, compression=compression, chunk_size=chunk_size,
                                    background=background)
        w = self.writer
        # the hot records go straight to the writer's methods (frame_message takes the
        # can.Message itself: Sink.frame's signature)
        self.frame = w.frame_message  # type: ignore[method-assign,assignment]
        self.signals = w.signals  # type: ignore[method-assign,assignment]
        self.node = w.node  # type: ignore[method-assign,assignment]
        self.stats = w.stats  # type: ignore[method-assign,assignment]

    def start(self, info: RunInfo) -> None:
        w = self.writer
        for name, data in info.dbc_files.items():
            w.add_attachment(f"dbc/{name}", data, media_type="application/x-dbc")
        w.add_attachment(f"config/{info.config_path.name}", info.config_text.encode(), media_type="application/yaml")
        w.add_metadata("run", {
            "name": info.name,
            "config": str(info.config_path),
            "roles": ",".join(info.roles),
            "clock": info.clock,
            "period_ns": str(info.period_ns),
            **{f"{k}_version": v for k, v in info.versions.items()},
        })
        for rname, d in info.role_summary.items():
            w.add_metadata(f"role/{rname}", {k: ",".join(v) for k, v in d.items()})
        for node in info.nodes:
            w.add_metadata(f"params/{node.name}", {k: f"{v} [{u}] ({s})" for k, v, u, s in node.params})
            w.add_metadata(f"ports/{node.name}", {
                port: json.dumps({"direction": p.direction, "unit": p.unit, "signal": p.signal})
                for port, p in node.ports.items()
            })

    def frame(self, log_ns: int, direction: str, frame: can.Message, channel: str, message: str) -> None:
        # replaced per instance by the writer's frame_message (this is the same call)
        self.writer.frame_message(log_ns, direction, frame, channel, message)

    def event(self, log_ns: int, kind: str, text: str, fields: Mapping[str, Any]) -> None:
        self.writer.event(log_ns, kind, text, **fields)

    def test_record(self, log_ns: int, kind: str, record: Mapping[str, Any]) -> None:
        self.writer.test_record(log_ns, kind, record)

    def attachment(self, name: str, data: bytes, media_type: str) -> None:
        self.writer.add_attachment(name, data, media_type=media_type)

    @property
    def failed(self) -> bool:
        """The file stopped at a write failure (a full disk): what was written stays readable."""
        return self.writer.error is not None

    def end(self, log_ns: int, summary: Mapping[str, Any]) -> None:
        if self.failed:  # the run's error already says why; nothing more can go into this file
            return
        self.writer.stats(log_ns, {"final": True, **summary})
        self.writer.add_metadata("run_stats", {k: json.dumps(v) for k, v in summary.items()})

    def close(self) -> None:
        self.writer.close()

    def threads(self) -> Sequence[HelperThread]:
        native_id = self.writer.thread_native_id
        return () if native_id is None else (HelperThread("rig-log-writer", native_id),)


@dataclass(frozen=True)
class FrameRecord:
    log_ns: int
    direction: str
    frame: can.Message
    channel: str
    message: str


@dataclass(frozen=True)
class ValuesRecord:
    log_ns: int
    name: str
    values: Mapping[str, Any]


@dataclass(frozen=True)
class EventRecord:
    log_ns: int
    kind: str
    text: str
    fields: Mapping[str, Any]


@dataclass
class MemorySink(Sink):
    """Keeps every record in lists (values copied, frames as given)."""

    info: RunInfo | None = None
    frames: list[FrameRecord] = field(default_factory=list)
    signal_records: list[ValuesRecord] = field(default_factory=list)
    node_records: list[ValuesRecord] = field(default_factory=list)
    stats_records: list[ValuesRecord] = field(default_factory=list)
    events: list[EventRecord] = field(default_factory=list)
    test_records: list[ValuesRecord] = field(default_factory=list)  # name = the record kind
    attachments: dict[str, bytes] = field(default_factory=dict)
    summary: Mapping[str, Any] | None = None
    closed: int = 0

    def start(self, info: RunInfo) -> None:
        self.info = info

    def frame(self, log_ns: int, direction: str, frame: can.Message, channel: str, message: str) -> None:
        self.frames.append(FrameRecord(log_ns, direction, frame, channel, message))

    def signals(self, log_ns: int, message: str, values: Mapping[str, float | int | str]) -> None:
        self.signal_records.append(ValuesRecord(log_ns, message, dict(values)))

    def node(self, log_ns: int, node: str, values: Mapping[str, float | int | str | bool]) -> None:
        self.node_records.append(ValuesRecord(log_ns, node, dict(values)))

    def stats(self, log_ns: int, stats: Mapping[str, Any]) -> None:
        self.stats_records.append(ValuesRecord(log_ns, "stats", dict(stats)))

    def event(self, log_ns: int, kind: str, text: str, fields: Mapping[str, Any]) -> None:
        self.events.append(EventRecord(log_ns, kind, text, dict(fields)))

    def test_record(self, log_ns: int, kind: str, record: Mapping[str, Any]) -> None:
        self.test_records.append(ValuesRecord(log_ns, kind, dict(record)))

    def attachment(self, name: str, data: bytes, media_type: str) -> None:
        self.attachments[name] = data

    def end(self, log_ns: int, summary: Mapping[str, Any]) -> None:
        self.summary = dict(summary)

    def close(self) -> None:
        self.closed += 1
