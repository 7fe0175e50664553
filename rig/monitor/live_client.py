"""The monitor as a client of a rig's live stream (``rig run CONFIG --live``): the published Foxglove
WebSocket protocol, spoken with the ``websockets`` package's sync client in the source's thread.

Connect offering the subprotocols ``foxglove.websocket.v1`` and ``foxglove.sdk.v1`` (the SDK's
server takes only the second; the Foxglove app offers both), read ``serverInfo``, then on every
``advertise`` subscribe to each channel (``unadvertise`` forgets it). Binary ``messageData`` frames
(opcode 0x01: uint32 LE subscription id, uint64 LE log time [ns], the JSON payload) are dispatched by
topic, as the MCAP log's channels are laid out (:mod:`rig.log.schemas`):

* ``/can/rx``, ``/can/tx``: a frame of the message its ``message`` field names (the rate, count);
  frames without one are counted as unknown, error frames as error frames, unreadable ones as bad;
* ``/signals/<Message>``, ``/nodes/<node>``: only the latest payload of each is kept and decoded
  once per flush (every :data:`FLUSH_NS`), whatever the rate;
* ``/rig/stats`` (``final``, ``stopped_by``), ``/rig/events`` (``kind``, ``text``, ``message``,
  ``role``, ``state``), ``/test/steps`` and ``/test/cases`` (shown as events).

With the ``assets`` capability it fetches ``rig://run`` (opcode 0x04 reply: uint32 request id, uint8
status 0 ok, uint32 error length, the error text, the data): the run's name, clock, period, roles,
DBC file names and node ports; then ``rig://dbc/<file>`` for each DBC, loaded strictly
(:func:`rig.dbc.load_dbc`) for the units and cycle times. A DBC that does not load leaves the monitor
without its units, with one warning. Everything the server sends is untrusted: malformed JSON,
wrong types and unknown ops are counted or ignored, never fatal; channels are bounded.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import struct
import tempfile
import time
from collections.abc import Mapping
from typing import Any

from websockets.exceptions import ConnectionClosed, InvalidHandshake, WebSocketException
from websockets.sync.client import ClientConnection, connect
from websockets.typing import Subprotocol

from rig.dbc import cycle_time_ms, e2e_layout, load_dbc
from rig.errors import RigError
from rig.live.address import DEFAULT_HOST, DEFAULT_PORT
from rig.log.schemas import (
    TEST_TOPICS,
    TOPIC_EVENTS,
    TOPIC_NODES_PREFIX,
    TOPIC_RX,
    TOPIC_SIGNALS_PREFIX,
    TOPIC_STATS,
    TOPIC_TX,
)
from rig.monitor.source import (
    BusCounters,
    CatalogUpdate,
    EndUpdate,
    EventUpdate,
    FramesSeen,
    MessageInfo,
    NodeInfo,
    NodeUpdate,
    RunUpdate,
    SignalInfo,
    SignalsUpdate,
    Source,
    SourceError,
    StatsUpdate,
    Tick,
    Update,
    Value,
)
from rig.monitor.state import RATE_TIMES_MAX

__all__ = ["FLUSH_NS", "SUBPROTOCOLS", "LiveSource"]

#: offered in this order; the SDK's server picks ``foxglove.sdk.v1``
SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
#: how often the thread hands the screen its coalesced updates [ns]
FLUSH_NS = 50_000_000
#: seconds to connect and get ``serverInfo``
CONNECT_TIMEOUT_S = 5.0
#: largest WebSocket message taken (a DBC asset) [bytes]
MAX_MESSAGE_BYTES = 32 * 1024 * 1024
#: channels subscribed at most
CHANNELS_MAX = 4096
#: status events taken from rig://state
STATE_EVENTS_MAX = 4096
OP_MESSAGE_DATA = 0x01
OP_FETCH_ASSET_RESPONSE = 0x04
_DATA_HEADER = struct.Struct("<BIQ")
_ASSET_HEADER = struct.Struct("<BIBI")
_TEST_KINDS = {topic: kind for kind, (topic, _schema) in TEST_TOPICS.items()}


def _describe(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) < 300 else text[:299] + "…"


def _number(value: object, default: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return default
    return float(value) if math.isfinite(value) else default


def _int(value: object) -> int:
    if isinstance(value, bool):
        return 0
    if isinstance(value, int):
        return value
    if isinstance(value, float) and math.isfinite(value):
        return int(value)
    return 0


def _str(value: object) -> str:
    return value if isinstance(value, str) else ""


def _values(doc: object) -> dict[str, Value] | None:
    """A ``/signals`` or ``/nodes`` payload's flat values (nested objects and lists left out)."""
    if not isinstance(doc, dict):
        return None
    out: dict[str, Value] = {}
    for key, value in doc.items():
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        if value is None or isinstance(value, bool | int | float | str):
            out[str(key)] = value
    return out


def stats_update(doc: Mapping[str, Any]) -> StatsUpdate:
    """A ``/rig/stats`` record (a window, or the final summary: ``e2e_errors`` a dict there)."""
    late = doc.get("lateness_us")
    p99 = _number(late.get("p99")) if isinstance(late, dict) else 0.0
    e2e = doc.get("e2e_errors")
    e2e_errors = sum(_int(v) for v in e2e.values()) if isinstance(e2e, dict) else _int(e2e)
    return StatsUpdate(_int(doc.get("cycles")), p99, _int(doc.get("overruns")), e2e_errors,
                       _int(doc.get("timeouts")), _int(doc.get("frames_in")), _int(doc.get("frames_out")),
                       doc.get("final") is True, _str(doc.get("stopped_by")))


def dbc_catalog(name: str, data: bytes) -> tuple[MessageInfo, ...]:
    """The messages of a DBC served as ``rig://dbc/<name>``, loaded strictly; RigError if it fails."""
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", os.path.basename(name))[:100] or "served.dbc"
    with tempfile.TemporaryDirectory(prefix="rig-monitor-") as tmp:
        path = os.path.join(tmp, safe)
        with open(path, "wb") as f:
            f.write(data)
        try:
            db = load_dbc(path)
        except RigError as exc:
            raise type(exc)(str(exc).replace(path, name)) from None
    infos = []
    for m in db.messages:
        try:
            protected = e2e_layout(m) is not None
        except RigError:
            protected = False
        cycle = cycle_time_ms(m)
        infos.append(MessageInfo(m.name, m.frame_id, bool(m.is_extended_frame), cycle or None,
                                 tuple(SignalInfo(s.name, str(s.unit or "")) for s in m.signals), protected))
    return tuple(infos)


def node_infos(doc: object) -> tuple[NodeInfo, ...]:
    """``rig://run``'s ``nodes`` as units per node: ``{node: {port: {"unit": ...}}}`` (the rig's sink),
    also ``{node: {"ports": {port: {"unit": ...}}}}``."""
    if not isinstance(doc, dict):
        return ()
    out = []
    for node, entry in list(doc.items())[:256]:
        ports = entry.get("ports", entry) if isinstance(entry, dict) else None
        if isinstance(ports, dict):
            units = {str(p): _str(v.get("unit")) for p, v in ports.items() if isinstance(v, dict)}
            out.append(NodeInfo(str(node), units))
    return tuple(out)


class LiveSource(Source):
    """A rig's live stream at ``ws://host:port`` (see the module docstring)."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, flush_ns: int = FLUSH_NS,
                 connect_timeout_s: float = CONNECT_TIMEOUT_S) -> None:
        super().__init__()
        shown = f"[{host}]" if ":" in host else host
        self.uri = f"ws://{shown}:{port}"
        self.description = f"live {self.uri}"
        self._flush_ns = flush_ns
        self._timeout = connect_timeout_s
        self._ws: ClientConnection | None = None
        self.server_info: dict[str, Any] = {}
        self._topics: dict[int, str] = {}  # subscription id -> topic
        self._subscribed: dict[int, int] = {}  # channel id -> subscription id
        self._next_sub = 1
        self._next_request = 1
        self._requests: dict[int, str] = {}  # request id -> asset uri
        self._dbc_pending: set[str] = set()
        self._catalog: list[MessageInfo] = []
        self._nodes_info: tuple[NodeInfo, ...] = ()
        # between flushes
        self._frames: dict[str, list[int]] = {}
        self._counts: dict[str, int] = {}
        self._signals: dict[str, bytes] = {}
        self._node_data: dict[str, bytes] = {}
        self._pending: list[Update] = []
        self._now_ns = 0
        self._n_frames = 0
        self._unknown = 0
        self._bad = 0
        self._error_frames = 0
        self._final = False

    # ------------------------------------------------------------------ open / close
    def _open(self) -> None:
        try:
            ws = connect(self.uri, subprotocols=[Subprotocol(p) for p in SUBPROTOCOLS], open_timeout=self._timeout,
                         max_size=MAX_MESSAGE_BYTES, close_timeout=1.0, compression=None, proxy=None,
                         legacy=True)
        except (OSError, InvalidHandshake, WebSocketException, TimeoutError, ValueError) as exc:
            raise SourceError(f"cannot connect to {self.uri}: {_describe(exc)}") from exc
        self._ws = ws
        try:
            first = ws.recv(timeout=self._timeout)
        except (TimeoutError, ConnectionClosed, WebSocketException, OSError) as exc:
            ws.close()
            raise SourceError(f"cannot connect to {self.uri}: no serverInfo from the server "
                              f"({_describe(exc)})") from exc
        self._handle(first)
        if not self.server_info:
            ws.close()
            raise SourceError(f"cannot connect to {self.uri}: the server did not start with serverInfo "
                              "(not a Foxglove WebSocket server?)")

    def _close(self) -> None:
        if self._ws is not None:
            with contextlib.suppress(OSError, WebSocketException):
                self._ws.close()

    # ------------------------------------------------------------------ the thread
    def _run(self) -> None:
        ws = self._ws
        assert ws is not None
        stopping = self._stopping
        capabilities = self.server_info.get("capabilities")
        if isinstance(capabilities, list) and "assets" in capabilities:
            self._fetch("rig://run")
        else:
            self._warn("the server serves no assets (no rig://run): no run info, no units")
        next_flush = time.monotonic() + self._flush_ns / 1e9
        while not stopping.is_set():
            wait = max(0.0, next_flush - time.monotonic())
            try:
                message = ws.recv(timeout=wait)
            except TimeoutError:
                message = None
            except (ConnectionClosed, WebSocketException, OSError):
                self._flush()
                self._push([EndUpdate("disconnected")])
                return
            if message is not None:
                self._handle(message)
            if time.monotonic() >= next_flush:
                self._flush()
                next_flush = time.monotonic() + self._flush_ns / 1e9
        self._flush()

    def _send(self, doc: Mapping[str, Any]) -> None:
        ws = self._ws
        if ws is not None:
            # a failed send: the receive loop sees the connection gone
            with contextlib.suppress(ConnectionClosed, WebSocketException, OSError):
                ws.send(json.dumps(doc))

    def _fetch(self, uri: str) -> None:
        request = self._next_request
        self._next_request += 1
        self._requests[request] = uri
        self._send({"op": "fetchAsset", "uri": uri, "requestId": request})

    def _warn(self, text: str) -> None:
        self._pending.append(EventUpdate(self._now_ns, "warning", f"rig monitor: {text}"))

    # ------------------------------------------------------------------ protocol
    def _handle(self, message: str | bytes) -> None:
        if isinstance(message, bytes):
            if message[:1] == b"\x01":
                self._data(message)
            elif message[:1] == b"\x04":
                self._asset(message)
            return
        try:
            doc = json.loads(message)
        except ValueError:
            return
        if not isinstance(doc, dict):
            return
        op = doc.get("op")
        if op == "serverInfo":
            self.server_info = doc
        elif op == "advertise":
            self._advertise(doc.get("channels"))
        elif op == "unadvertise":
            ids = doc.get("channelIds")
            for cid in ids if isinstance(ids, list) else ():
                sub = self._subscribed.pop(cid, None) if isinstance(cid, int) else None
                if sub is not None:
                    self._topics.pop(sub, None)
        elif op == "status":
            level = doc.get("level")
            if isinstance(level, int) and level >= 1:  # warning, error
                self._warn(f"server: {_str(doc.get('message'))}")

    def _advertise(self, channels: object) -> None:
        subs = []
        for ch in channels if isinstance(channels, list) else ():
            if not isinstance(ch, dict):
                continue
            cid, topic = ch.get("id"), ch.get("topic")
            if (not isinstance(cid, int) or isinstance(cid, bool) or not isinstance(topic, str)
                    or cid in self._subscribed or len(self._subscribed) >= CHANNELS_MAX):
                continue
            sub = self._next_sub
            self._next_sub += 1
            self._subscribed[cid] = sub
            self._topics[sub] = topic
            subs.append({"id": sub, "channelId": cid})
        if subs:
            self._send({"op": "subscribe", "subscriptions": subs})

    def _data(self, message: bytes) -> None:
        if len(message) < _DATA_HEADER.size:
            self._bad += 1
            return
        _op, sub, log_ns = _DATA_HEADER.unpack_from(message)
        topic = self._topics.get(sub)
        if topic is None:
            return
        if log_ns > self._now_ns:
            self._now_ns = log_ns
        payload = message[_DATA_HEADER.size:]
        if topic in (TOPIC_RX, TOPIC_TX):
            self._frame(payload, log_ns)
        elif topic.startswith(TOPIC_SIGNALS_PREFIX):
            self._signals[topic[len(TOPIC_SIGNALS_PREFIX):]] = payload
        elif topic.startswith(TOPIC_NODES_PREFIX):
            self._node_data[topic[len(TOPIC_NODES_PREFIX):]] = payload
        elif topic == TOPIC_STATS:
            doc = self._json(payload)
            if isinstance(doc, dict):
                update = stats_update(doc)
                self._final = self._final or update.final
                self._pending.append(update)
        elif topic == TOPIC_EVENTS:
            doc = self._json(payload)
            if isinstance(doc, dict):
                self._pending.append(EventUpdate(log_ns, _str(doc.get("kind")) or "?", _str(doc.get("text")),
                                                 _str(doc.get("message")), _str(doc.get("role")),
                                                 _str(doc.get("state"))))
        elif topic in _TEST_KINDS:
            doc = self._json(payload)
            if isinstance(doc, dict):
                kind = _TEST_KINDS[topic]
                text = f"{kind} {_str(doc.get('case'))} {_str(doc.get('name'))}: {_str(doc.get('verdict'))}"
                self._pending.append(EventUpdate(log_ns, "test", text))

    def _json(self, payload: bytes) -> object:
        try:
            return json.loads(payload)
        except ValueError:  # also UnicodeDecodeError
            self._bad += 1
            return None

    def _frame(self, payload: bytes, log_ns: int) -> None:
        doc = self._json(payload)
        if not isinstance(doc, dict):
            if doc is not None:
                self._bad += 1
            return
        self._n_frames += 1
        if doc.get("error") is True:
            self._error_frames += 1
            return
        name = doc.get("message")
        if not isinstance(name, str) or not name:
            self._unknown += 1
            return
        times = self._frames.get(name)
        if times is None:
            if len(self._frames) >= CHANNELS_MAX:
                return
            times = self._frames[name] = []
        times.append(log_ns)
        if len(times) > RATE_TIMES_MAX:
            del times[: len(times) - RATE_TIMES_MAX]
        self._counts[name] = self._counts.get(name, 0) + 1

    def _asset(self, message: bytes) -> None:
        if len(message) < _ASSET_HEADER.size:
            return
        _op, request, status, err_len = _ASSET_HEADER.unpack_from(message)
        uri = self._requests.pop(request, None)
        if uri is None:
            return
        start = _ASSET_HEADER.size
        error = message[start:start + err_len].decode("utf-8", "replace")
        data = message[start + err_len:]
        if status != 0:
            self._warn(f"{uri}: {error or 'not served'}" + ("" if uri != "rig://run" else
                                                            " (no run info, no units)"))
            if uri.startswith("rig://dbc/"):
                self._dbc_done(uri)
            return
        if uri == "rig://run":
            self._run_info(data)
        elif uri == "rig://state":
            self._state(data)
        elif uri.startswith("rig://dbc/"):
            name = uri[len("rig://dbc/"):]
            try:
                self._catalog.extend(dbc_catalog(name, data))
            except RigError as exc:
                self._warn(f"{exc} (shown without its units)")
            except Exception as exc:  # cantools on a DBC it cannot take
                self._warn(f"{name}: {type(exc).__name__}: {_describe(exc)} (shown without its units)")
            self._dbc_done(uri)

    def _dbc_done(self, uri: str) -> None:
        self._dbc_pending.discard(uri)
        if not self._dbc_pending:
            self._pending.append(CatalogUpdate(tuple(self._catalog), self._nodes_info))

    def _state(self, data: bytes) -> None:
        """``rig://state``: the latest E2E-state and timeout event of each message before this client
        came, applied as the events they were."""
        doc = self._json(data)
        events = doc.get("events") if isinstance(doc, dict) else None
        if not isinstance(events, list):
            self._warn("rig://state is not a JSON object with events (statuses from now on)")
            return
        for e in events[:STATE_EVENTS_MAX]:
            if isinstance(e, dict):
                self._pending.append(EventUpdate(_int(e.get("log_ns")), _str(e.get("kind")) or "?",
                                                 _str(e.get("text")), _str(e.get("message")),
                                                 _str(e.get("role")), _str(e.get("state"))))

    def _run_info(self, data: bytes) -> None:
        doc = self._json(data)
        if not isinstance(doc, dict):
            self._warn("rig://run is not a JSON object (no run info, no units)")
            return
        roles = doc.get("roles")
        self._pending.append(RunUpdate(_str(doc.get("name")), _str(doc.get("config")), _str(doc.get("clock")),
                                       _int(doc.get("period_ns")),
                                       tuple(r for r in roles if isinstance(r, str))[:32]
                                       if isinstance(roles, list) else ()))
        self._nodes_info = node_infos(doc.get("nodes"))
        self._fetch("rig://state")  # what the status events said before this client came
        dbcs = doc.get("dbc")
        names = [d for d in dbcs if isinstance(d, str) and d][:16] if isinstance(dbcs, list) else []
        if not names:
            self._pending.append(CatalogUpdate((), self._nodes_info))
        for name in names:
            uri = f"rig://dbc/{name}"
            self._dbc_pending.add(uri)
            self._fetch(uri)

    def _flush(self) -> None:
        out = self._pending
        self._pending = []
        for name, times in self._frames.items():
            if times:
                out.append(FramesSeen(name, self._counts.get(name, 0), tuple(times)))
                times.clear()
                self._counts[name] = 0
        for name, payload in self._signals.items():
            values = _values(self._json(payload))
            if values is not None:
                out.append(SignalsUpdate(name, values))
        self._signals.clear()
        for node, payload in self._node_data.items():
            values = _values(self._json(payload))
            if values is not None:
                out.append(NodeUpdate(node, values))
        self._node_data.clear()
        out.append(BusCounters(self._n_frames, self._unknown, (), self._bad, 0, self._error_frames))
        if self._now_ns:
            out.append(Tick(self._now_ns))
        self._push(out)
