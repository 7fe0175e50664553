"""``LiveSink``: the run's records to the Foxglove live stream, from the loop thread.

The same topics, schemas and JSON bytes as the MCAP log (:mod:`rig.log.schemas`,
:mod:`rig.log.payloads`), so a Foxglove layout made for a recorded run works live. Per record the
loop thread tests the channel's subscriber count (kept by the server's callbacks); only then it
encodes the record and hands the bytes to the SDK (``Channel.log``: queued per client, never waits),
so an unwatched stream costs the loop almost nothing and a watched one about a microsecond or two
per message (``bench/bench_live.py``). Nothing is buffered here: a client that falls behind loses
its own oldest messages in the SDK (:mod:`rig.live.server`).

Channels: ``/can/rx``, ``/can/tx``, ``/rig/events``, ``/rig/stats``, ``/test/*``, one
``/signals/<Message>`` per message the run decodes (:attr:`rig.sinks.RunInfo.signals`) and one
``/nodes/<node>`` per logged node, all created before the server listens.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import can

from rig.live.address import LiveAddress
from rig.live.server import DEFAULT_BACKLOG, LiveChannel, LiveReport, LiveServer
from rig.log.payloads import FrameEncoder, ObjectEncoder, dumps
from rig.log.schemas import (
    EVENT_SCHEMA,
    FRAME_SCHEMA,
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
    signals_schema,
    stats_schema,
    test_record_schema,
)
from rig.sinks import RunInfo, Sink

_NOT_JSON = (TypeError, ValueError, AttributeError, OverflowError)
#: event kinds whose latest per message rig://state serves: kind -> the status it tells
_STATUS_KINDS = {"e2e_state": "e2e", "timeout": "timeout", "timeout_end": "timeout"}
#: messages (role, message, status) rig://state keeps
STATUS_KEPT = 4096


class LiveSink(Sink):
    """A :class:`rig.sinks.Sink` serving the run on a Foxglove WebSocket at ``address``.

    The server starts in :meth:`start` (when the rig is built, before its first cycle); :attr:`url`
    says where. :meth:`report` tells what it sent and to whom. ``backlog``: messages the SDK keeps per
    client before that client loses its oldest ones.
    """

    def __init__(self, address: LiveAddress, *, backlog: int = DEFAULT_BACKLOG) -> None:
        self.address = address
        self.backlog = backlog
        self.server: LiveServer | None = None
        self._frames = FrameEncoder()
        self._signals: dict[str, tuple[LiveChannel, ObjectEncoder]] = {}
        self._nodes: dict[str, tuple[LiveChannel, ObjectEncoder]] = {}
        self._tests: dict[str, LiveChannel] = {}
        self._status: dict[tuple[str, str, str], tuple[int, dict[str, Any]]] = {}

    @property
    def url(self) -> str:
        """``ws://host:port`` (the port the system picked for port 0, once started)."""
        return self.server.url if self.server is not None else f"ws://{self.address.host}:{self.address.port}"

    def start(self, info: RunInfo) -> None:
        server = self.server = LiveServer(self.address, name=f"rig {info.name}", backlog=self.backlog,
                                          assets={**_assets(info), "state": self._state_asset})
        self._rx = server.channel(TOPIC_RX, SCHEMA_FRAME, FRAME_SCHEMA)
        self._tx = server.channel(TOPIC_TX, SCHEMA_FRAME, FRAME_SCHEMA)
        self._events = server.channel(TOPIC_EVENTS, SCHEMA_EVENT, EVENT_SCHEMA)
        self._stats = server.channel(TOPIC_STATS, SCHEMA_STATS, stats_schema(info.stats_sample))
        for message, names in info.signals.items():
            self._signal_out(message, dict.fromkeys(names, 0.0))
        for node in info.nodes:
            if node.sample:
                self._node_out(node.name, node.sample)
        for kind, (topic, title) in TEST_TOPICS.items():
            self._tests[kind] = server.channel(topic, title, test_record_schema(kind))
        server.start()  # every channel exists before the first client can connect

    def _signal_out(self, message: str, values: Mapping[str, Any]) -> tuple[LiveChannel, ObjectEncoder]:
        assert self.server is not None
        ch = self.server.channel(TOPIC_SIGNALS_PREFIX + message, SCHEMA_SIGNALS_PREFIX + message,
                                 signals_schema(message, values))
        out = self._signals[message] = (ch, ObjectEncoder())
        return out

    def _node_out(self, node: str, values: Mapping[str, Any]) -> tuple[LiveChannel, ObjectEncoder]:
        assert self.server is not None
        ch = self.server.channel(TOPIC_NODES_PREFIX + node, SCHEMA_NODE_PREFIX + node, node_schema(node, values))
        out = self._nodes[node] = (ch, ObjectEncoder())
        return out

    # ------------------------------------------------------------------ the loop's hot paths
    def frame(self, log_ns: int, direction: str, frame: can.Message, channel: str, message: str) -> None:
        ch = self._tx if direction == "tx" else self._rx
        if ch.subscribers:
            try:
                payload = self._frames(frame, channel, message)
            except _NOT_JSON:
                self._not_json()
                return
            ch.channel.log(payload, log_time=log_ns)
            ch.logged += 1

    def signals(self, log_ns: int, message: str, values: Mapping[str, float | int | str]) -> None:
        ch, encode = self._signals.get(message) or self._signal_out(message, values)
        if ch.subscribers:
            self._object(ch, encode, log_ns, values)

    def node(self, log_ns: int, node: str, values: Mapping[str, float | int | str | bool]) -> None:
        ch, encode = self._nodes.get(node) or self._node_out(node, values)
        if ch.subscribers:
            self._object(ch, encode, log_ns, values)

    def _object(self, ch: LiveChannel, encode: ObjectEncoder, log_ns: int, values: Mapping[str, Any]) -> None:
        try:
            payload = encode(values)
        except _NOT_JSON:
            self._not_json()
            return
        ch.channel.log(payload, log_time=log_ns)
        ch.logged += 1

    def _dumps(self, ch: LiveChannel, log_ns: int, record: Mapping[str, Any]) -> None:
        if ch.subscribers:
            try:
                payload = dumps(record)
            except _NOT_JSON:
                self._not_json()
                return
            ch.channel.log(payload, log_time=log_ns)
            ch.logged += 1

    def _not_json(self) -> None:
        if self.server is not None:
            self.server.encode_errors += 1

    # ------------------------------------------------------------------ the rarer records
    def stats(self, log_ns: int, stats: Mapping[str, Any]) -> None:
        self._dumps(self._stats, log_ns, stats)

    def event(self, log_ns: int, kind: str, text: str, fields: Mapping[str, Any]) -> None:
        record = {"kind": kind, "text": text, **fields}
        group = _STATUS_KINDS.get(kind)
        if group is not None:  # the latest status event per message: rig://state, for late clients
            key = (group, str(fields.get("role", "")), str(fields.get("message", "")))
            if key in self._status or len(self._status) < STATUS_KEPT:
                self._status[key] = (log_ns, record)
        self._dumps(self._events, log_ns, record)

    def _state_asset(self) -> bytes:
        """``rig://state``: the latest E2E state and timeout event of each received message, oldest
        first (``log_ns`` added), so a client that connects late knows what the events said before."""
        latest = sorted(dict(self._status).values(), key=lambda e: e[0])
        try:
            return dumps({"events": [{"log_ns": t, **record} for t, record in latest]})
        except TypeError:
            return b'{"events":[]}'

    def test_record(self, log_ns: int, kind: str, record: Mapping[str, Any]) -> None:
        ch = self._tests.get(kind)
        if ch is not None:
            self._dumps(ch, log_ns, record)

    def attachment(self, name: str, data: bytes, media_type: str) -> None:
        if self.server is not None:
            self.server.assets[name] = data

    def end(self, log_ns: int, summary: Mapping[str, Any]) -> None:
        if self.server is not None:
            self._dumps(self._stats, log_ns, {"final": True, **summary})

    def report(self) -> LiveReport | None:
        """What the stream sent, and to whom (None before :meth:`start`)."""
        return self.server.report() if self.server is not None else None

    def close(self) -> None:
        if self.server is not None:
            self.server.close()


def _assets(info: RunInfo) -> dict[str, bytes]:
    """What a recorded log holds as attachments and metadata, for ``fetchAsset``."""
    run = {
        "name": info.name,
        "config": str(info.config_path),
        "clock": info.clock,
        "period_ns": info.period_ns,
        "roles": list(info.roles),
        "versions": dict(info.versions),
        "dbc": sorted(info.dbc_files),
        "signals": {m: list(names) for m, names in info.signals.items()},
        "models": {n.name: n.model for n in info.nodes},
        "nodes": {n.name: {p: {"direction": i.direction, "unit": i.unit, "signal": i.signal}
                           for p, i in n.ports.items()}
                  for n in info.nodes},
    }
    assets = {"run": json.dumps(run, sort_keys=True).encode()}
    assets.update({f"dbc/{name}": data for name, data in info.dbc_files.items()})
    assets[f"config/{info.config_path.name}"] = info.config_text.encode()
    return assets
