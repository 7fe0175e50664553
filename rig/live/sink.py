"""``LiveSink``: the run's records to the Foxglove live stream, sent in the loop's idle time.

The same topics, schemas and JSON bytes as the MCAP log (:mod:`rig.log.schemas`,
:mod:`rig.log.payloads`), so a Foxglove layout made for a recorded run works live.

Per record the loop tests the channel's subscriber count (kept by the server's callbacks) and, when
someone subscribed, appends the record to a deque: that is all the record costs inside a cycle.
The encoding and the hand-over to the SDK (``Channel.log``: queued per client, never waits) happen
in the loop's idle time (:meth:`LiveSink.idle`: before a cycle, within the time left to its
deadline, in the loop's own thread), in batches every :data:`SEND_EVERY_NS` (10 ms: a live view
is 10 ms behind the run at most, Foxglove draws every 16 ms). A thread of its own would compete
with the loop for the GIL (the loop, waking, waits behind whatever it is encoding) and one
``Channel.log`` that wakes the SDK's sending thread costs ~25 us of CPU on a small VM (a futex
wake-up): both showed up in the loop's lateness (``bench/bench_live.py``). At most
:data:`MAX_PENDING` records wait; past that new ones are dropped and counted (``LiveServer.dropped``,
in the report: the stream wanted more than the loop's spare time). A client that falls behind loses
its own oldest messages in the SDK (:mod:`rig.live.server`).

Channels: ``/can/rx``, ``/can/tx``, ``/rig/events``, ``/rig/stats``, ``/test/*``, one
``/signals/<Message>`` per message the run decodes (:attr:`rig.sinks.RunInfo.signals`) and one
``/nodes/<node>`` per logged node, all created before the server listens.
"""

from __future__ import annotations

import json
import time
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any, Final

import can
import foxglove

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
_FRAME, _OBJECT, _DUMPS = 0, 1, 2  # what a pending record needs: the frame encoder, its channel's, dumps
_LOG = foxglove.Channel.log
#: records wait for the loop's idle time until the oldest has waited this long [ns] ...
SEND_EVERY_NS: Final = 10_000_000
#: ... or this many wait
SEND_BATCH: Final = 256
#: records waiting for the loop's idle time at most; beyond, new ones are dropped and counted
MAX_PENDING: Final = 50_000
#: event kinds whose latest per message rig://state serves: kind -> the status it tells
_STATUS_KINDS = {"e2e_state": "e2e", "timeout": "timeout", "timeout_end": "timeout"}
#: messages (role, message, status) rig://state keeps
STATUS_KEPT = 4096


class LiveSink(Sink):
    """A :class:`rig.sinks.Sink` serving the run on a Foxglove WebSocket at ``address``.

    The server starts in :meth:`start` (when the rig is built, before its first cycle); :attr:`url`
    says where. :meth:`report` tells what it sent and to whom. ``backlog``: messages the SDK keeps per
    client before that client loses its oldest ones. With ``server`` (one :class:`LiveServer` for a
    series of runs, e.g. the cases of ``rig test``) the sink adds its run's channels and assets to it,
    starts it if it is not listening yet, and leaves it open at :meth:`close`: clients stay connected
    and subscribed from one run to the next.
    """

    def __init__(self, address: LiveAddress | None = None, *, backlog: int = DEFAULT_BACKLOG,
                 server: LiveServer | None = None, late_wait_s: float | None = None) -> None:
        if server is not None:
            address = server.address
        elif address is None:
            raise ValueError("LiveSink: give an address (a server of its own) or a server (shared)")
        self.address: LiveAddress = address
        self.backlog = backlog
        self.server: LiveServer | None = server
        self._owns_server = server is None
        #: a shared server already watched: how long to wait for a client to subscribe the channels
        #: this run adds (late advertised ones) before the run starts [s]; None: do not wait
        self.late_wait_s = late_wait_s
        self._frames = FrameEncoder()
        self._signals: dict[str, tuple[LiveChannel, ObjectEncoder]] = {}
        self._nodes: dict[str, tuple[LiveChannel, ObjectEncoder]] = {}
        self._tests: dict[str, LiveChannel] = {}
        self._status: dict[tuple[str, str, str], tuple[int, dict[str, Any]]] = {}
        #: records of watched channels, sent in the loop's idle time (:meth:`idle`)
        self._pending: deque[tuple[Any, ...]] = deque()
        self.max_pending = MAX_PENDING
        self._waiting_since: int | None = None  # perf_counter_ns when records began to wait

    @property
    def url(self) -> str:
        """``ws://host:port`` (the port the system picked for port 0, once started)."""
        return self.server.url if self.server is not None else f"ws://{self.address.host}:{self.address.port}"

    def start(self, info: RunInfo) -> None:
        assets: dict[str, bytes | Callable[[], bytes]] = {**_assets(info), "state": self._state_asset}
        if self.server is None:
            self.server = LiveServer(self.address, name=f"rig {info.name}", backlog=self.backlog)
        server = self.server
        server.assets.update(assets)  # a shared server (rig test): this run's from now on
        known = set(server.channels)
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
        late = [ch for topic, ch in server.channels.items() if topic not in known] if server.listening else []
        server.start()  # every channel exists before the first client can connect
        if late and self.late_wait_s is not None and server.watched:
            # a client watches a shared server, and this run advertises channels it could not know
            # (another rig's): the run starts once it subscribed one of them, or after late_wait_s
            server.wait_for_client(self.late_wait_s, channels=late)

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
            self._put((ch, _FRAME, log_ns, frame, channel, message))

    def signals(self, log_ns: int, message: str, values: Mapping[str, float | int | str]) -> None:
        ch, encode = self._signals.get(message) or self._signal_out(message, values)
        if ch.subscribers:
            self._put((ch, _OBJECT, log_ns, encode, values, None))

    def node(self, log_ns: int, node: str, values: Mapping[str, float | int | str | bool]) -> None:
        ch, encode = self._nodes.get(node) or self._node_out(node, values)
        if ch.subscribers:
            self._put((ch, _OBJECT, log_ns, encode, values, None))

    def _record(self, ch: LiveChannel, log_ns: int, record: Mapping[str, Any]) -> None:
        if ch.subscribers:
            self._put((ch, _DUMPS, log_ns, record, None, None))

    def _put(self, item: tuple[Any, ...]) -> None:
        """One record of a watched channel for the idle time; dropped and counted past MAX_PENDING."""
        pending = self._pending
        if len(pending) < self.max_pending:
            pending.append(item)
        elif self.server is not None:  # counted on the server: a shared one reports every run's
            self.server.dropped += 1

    # ------------------------------------------------------------------ the loop's idle time
    def idle(self, budget_ns: int | None) -> None:
        """Send what waits, in batches: once the oldest has waited :data:`SEND_EVERY_NS` or
        :data:`SEND_BATCH` records wait, until ``budget_ns`` [ns] is spent (None: no deadline).
        Batches matter: the first ``Channel.log`` after a pause wakes the SDK's sending thread (~25 us
        of CPU in a VM, the next ones ~3 us): once per 10 ms, not once per cycle."""
        pending = self._pending
        if not pending:
            return
        now = time.perf_counter_ns()
        if self._waiting_since is None:
            self._waiting_since = now
        if now - self._waiting_since < SEND_EVERY_NS and len(pending) < SEND_BATCH:
            return
        self._send(None if budget_ns is None else now + budget_ns)

    def _send(self, end_ns: int | None) -> None:
        """Encode and log the waiting records until ``perf_counter_ns()`` reaches ``end_ns`` (None: all)."""
        pending, frames, log, perf = self._pending, self._frames, _LOG, time.perf_counter_ns
        while pending:
            ch, kind, log_ns, a, b, c = pending.popleft()
            try:
                if kind == _FRAME:
                    payload = frames(a, b, c)
                elif kind == _OBJECT:
                    payload = a(b)
                else:
                    payload = dumps(a)
            except _NOT_JSON:
                self._not_json()
                continue
            log(ch.channel, payload, log_time=log_ns)
            ch.logged += 1
            if end_ns is not None and perf() >= end_ns:
                return
        self._waiting_since = None

    def _not_json(self) -> None:
        if self.server is not None:
            self.server.encode_errors += 1

    # ------------------------------------------------------------------ the rarer records
    def stats(self, log_ns: int, stats: Mapping[str, Any]) -> None:
        self._record(self._stats, log_ns, stats)

    def event(self, log_ns: int, kind: str, text: str, fields: Mapping[str, Any]) -> None:
        record = {"kind": kind, "text": text, **fields}
        group = _STATUS_KINDS.get(kind)
        if group is not None:  # the latest status event per message: rig://state, for late clients
            key = (group, str(fields.get("role", "")), str(fields.get("message", "")))
            if key in self._status or len(self._status) < STATUS_KEPT:
                self._status[key] = (log_ns, record)
        self._record(self._events, log_ns, record)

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
            self._record(ch, log_ns, record)

    def attachment(self, name: str, data: bytes, media_type: str) -> None:
        if self.server is not None:
            self.server.assets[name] = data

    def end(self, log_ns: int, summary: Mapping[str, Any]) -> None:
        if self.server is not None:
            self._record(self._stats, log_ns, {"final": True, **summary})

    def wait_for_client(self, timeout_s: float) -> bool:
        """:meth:`LiveServer.wait_for_client` of the sink's server (False before :meth:`start`)."""
        return self.server.wait_for_client(timeout_s) if self.server is not None else False

    def report(self) -> LiveReport | None:
        """What the stream sent, and to whom (None before :meth:`start`)."""
        return self.server.report() if self.server is not None else None

    def close(self) -> None:
        """What is still waiting sent, then the server stopped (unless shared); safe twice."""
        self._send(None)
        if self.server is not None and self._owns_server:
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
