"""The live stream's Foxglove WebSocket server (foxglove-sdk), its channels and its clients.

One :class:`LiveServer` per run, in a ``foxglove.Context`` of its own (channels of one run never
reach another's server). Its channels are created before the server listens: a client's first
``advertise`` lists every channel the run will have, so it never subscribes to a channel advertised
a moment before (the SDK sometimes answers such a subscribe "Unknown channel ID" and the channel
stays silent). A channel created later (a topic no plan foresaw) is advertised to the clients then.

The SDK's server runs on its own threads (Rust, no GIL): :meth:`foxglove.Channel.log` only queues the
message for each subscribed client (``try_send``, never waits). A client that cannot keep up loses
its oldest messages (the SDK keeps at most ``backlog`` per client); the SDK says so in a throttled
log line ("outbox for client ... full", at most every 30 s), which is all it exposes of a client's
losses: :class:`LiveReport` counts those notices, and per client the messages the rig offered it
(logged on a channel while the client was subscribed to it).

Assets (the Foxglove protocol's ``fetchAsset``) give a client what a recorded log holds as
attachments: ``rig://run`` (the run as JSON), ``rig://dbc/<file>``, ``rig://config/<file>``, and
``rig://state`` (the latest E2E-state and timeout event of each message: what a client that
connects late missed).
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Final

import foxglove
from foxglove.websocket import ChannelView, Client, ServerListener, WebSocketServer

from rig.errors import RigError
from rig.live.address import LiveAddress
from rig.log.schemas import MESSAGE_ENCODING, SCHEMA_ENCODING, schema_bytes

#: messages the SDK keeps per client before it drops that client's oldest ones
DEFAULT_BACKLOG: Final = 4096
ASSET_PREFIX: Final = "rig://"
#: how long closing gives the SDK's threads to send the last messages to subscribed clients [s]
FLUSH_S: Final = 0.3
#: how long closing waits for the clients to close their connections [s]
STOP_WAIT_S: Final = 2.0
#: once a client subscribed a first channel, the time given to the other subscriptions it sends
#: with it [s] (Foxglove subscribes a layout's topics in requests of their own)
SUBSCRIBE_SETTLE_S: Final = 0.2

_REGISTERED = re.compile(r"Registered client (\S+)")
_OUTBOX_FULL = re.compile(r"outbox for client (\S+) full")


class LiveError(RigError, OSError):
    """The live stream cannot start (the address is taken, not this machine's ...)."""


@dataclass
class ClientReport:
    """One client of the stream: the channels it subscribed and the messages the rig offered it."""

    client_id: int
    subscribed: int = 0  # channels subscribed now
    subscriptions: int = 0  # subscribes over the run
    offered: int = 0  # messages logged on its channels while it was subscribed (closed subscriptions)


@dataclass
class LiveReport:
    """What the stream did: clients, messages, the SDK's notices of clients falling behind."""

    url: str
    messages: int  # messages given to the server (a subscriber was there)
    connections: int  # clients the SDK registered
    outbox_full: int  # the SDK's "outbox for client ... full" notices (throttled: at most every 30 s)
    encode_errors: int
    clients: list[ClientReport] = field(default_factory=list)
    dropped: int = 0  # records not kept: more than the loop's idle time could send was waiting

    def line(self) -> str:
        """One line for a run's summary."""
        offered = sum(c.offered for c in self.clients)
        text = (f"live stream {self.url}: {self.connections} client(s), {self.messages} messages sent, "
                f"{offered} offered to clients")
        if self.outbox_full:
            text += (f"; a client fell behind ({self.outbox_full} notice(s) of a full outbox: the SDK "
                     "dropped its oldest messages)")
        if self.encode_errors:
            text += f"; {self.encode_errors} records not JSON-able, not sent"
        if self.dropped:
            text += f"; {self.dropped} records dropped (more than the loop's idle time could send)"
        return text


class LiveChannel:
    """A channel of the stream as the sink's hot path reads it: the SDK channel, its subscribers
    (kept by the server's callbacks, so the loop tests an int, not the SDK) and the messages logged."""

    __slots__ = ("channel", "id", "logged", "subscribers", "topic")

    def __init__(self, channel: foxglove.Channel) -> None:
        self.channel = channel
        self.id = channel.id()
        self.topic = channel.topic()
        self.subscribers = 0
        self.logged = 0


class _Notices(logging.Handler):
    """The SDK's log lines (it logs through Python's ``logging``, logger ``foxglove.*``): the client
    registrations and full outboxes counted, nothing printed over the run's output."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.lock_ = threading.Lock()
        self.registered = 0
        self.outbox_full = 0

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = record.getMessage()
        except Exception:  # a record that cannot format: nothing to count
            return
        with self.lock_:
            if _REGISTERED.search(text):
                self.registered += 1
            elif _OUTBOX_FULL.search(text):
                self.outbox_full += 1


class _Listener(ServerListener):
    """The SDK's server callbacks (its threads, with the GIL): subscriptions per client."""

    def __init__(self, server: LiveServer) -> None:
        self.server = server

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.server._subscribed(client.id, channel.id)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self.server._unsubscribed(client.id, channel.id)


class LiveServer:
    """The Foxglove WebSocket server of one run (context manager; :meth:`close` is safe twice).

    :meth:`channel` creates channels (before :meth:`start`: all the run will have); :meth:`start`
    listens at ``address``. A sink logs on a :class:`LiveChannel` while it has subscribers and counts
    what it logged there (``logged``: what each client was offered follows from it).
    """

    def __init__(self, address: LiveAddress, *, name: str, backlog: int = DEFAULT_BACKLOG,
                 assets: Mapping[str, bytes | Callable[[], bytes]] | None = None,
                 on_listen: Callable[[str], None] | None = None) -> None:
        self.address = address
        self.name = name
        self.backlog = backlog
        self.on_listen = on_listen  # called with the URL once the server listens
        #: ``rig://<name>`` -> its bytes, or what makes them when a client asks (the SDK's thread)
        self.assets: dict[str, bytes | Callable[[], bytes]] = dict(assets or {})
        self.context = foxglove.Context()
        self.channels: dict[str, LiveChannel] = {}
        self._by_id: dict[int, LiveChannel] = {}
        self.encode_errors = 0  # records its sinks could not encode
        self.dropped = 0  # records its sinks dropped: more waited than the loop's idle time could send
        self._server: WebSocketServer | None = None
        self._port = 0
        self._clients: dict[int, ClientReport] = {}
        self._since: dict[tuple[int, int], int] = {}  # (client, channel) -> count at its subscribe
        self._lock = threading.Lock()
        self._notices = _Notices()
        self._closed = False
        self.stop_timed_out = False  # a client had not closed STOP_WAIT_S after the stop

    # ------------------------------------------------------------------ channels
    def channel(self, topic: str, schema_name: str, schema: Mapping[str, Any]) -> LiveChannel:
        """The channel of ``topic`` (created with its JSON schema on first call)."""
        ch = self.channels.get(topic)
        if ch is None:
            ch = LiveChannel(foxglove.Channel(
                topic,
                schema=foxglove.Schema(name=schema_name, encoding=SCHEMA_ENCODING, data=schema_bytes(schema)),
                message_encoding=MESSAGE_ENCODING,
                context=self.context,
            ))
            self.channels[topic] = self._by_id[ch.id] = ch
        return ch

    # ------------------------------------------------------------------ server
    def start(self) -> None:
        """Listen at the address (LiveError, one line, when it cannot)."""
        if self._server is not None:
            return
        sdk_log = logging.getLogger("foxglove")
        if self._notices not in sdk_log.handlers:
            sdk_log.addHandler(self._notices)
        sdk_log.setLevel(logging.INFO)
        sdk_log.propagate = False  # its lines go to the report, not over the run's output
        a = self.address
        try:
            self._server = foxglove.start_server(
                name=self.name, host=a.host, port=a.port, context=self.context,
                server_listener=_Listener(self), asset_handler=self._asset,
                supported_encodings=[MESSAGE_ENCODING], message_backlog_size=self.backlog,
            )
        except Exception as exc:  # the SDK raises RuntimeError / OSError-like errors of its own
            raise LiveError(f"--live {a.host}:{a.port}: cannot listen: {_cause(exc)}") from None
        self._port = self._server.port
        if self.on_listen is not None:
            self.on_listen(self.url)

    @property
    def listening(self) -> bool:
        """True between :meth:`start` and :meth:`close`."""
        return self._server is not None

    @property
    def watched(self) -> bool:
        """True while a client has a channel subscribed."""
        return any(ch.subscribers for ch in self.channels.values())

    def wait_for_client(self, timeout_s: float, *, channels: Iterable[LiveChannel] | None = None,
                        poll_s: float = 0.05) -> bool:
        """Block until a client subscribed one of ``channels`` (default: any channel), then
        :data:`SUBSCRIBE_SETTLE_S` more for its other subscriptions; or until ``timeout_s`` [s]
        passed (True: one did). For before a run's first cycle: the SDK's threads take the
        subscriptions meanwhile."""
        watch = list(self.channels.values() if channels is None else channels)
        deadline = time.monotonic() + timeout_s
        while not self._closed:
            if any(ch.subscribers for ch in watch):
                time.sleep(SUBSCRIBE_SETTLE_S)
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            time.sleep(min(poll_s, left))
        return False

    @property
    def port(self) -> int:
        """The port it listens on (the system's pick for port 0); 0 before :meth:`start`."""
        return self._port

    @property
    def url(self) -> str:
        host = f"[{self.address.host}]" if ":" in self.address.host else self.address.host
        return f"ws://{host}:{self._port or self.address.port}"

    def _asset(self, uri: str) -> bytes | None:
        if not uri.startswith(ASSET_PREFIX):
            return None
        asset = self.assets.get(uri[len(ASSET_PREFIX):])
        return asset() if callable(asset) else asset

    # ------------------------------------------------------------------ clients (SDK threads)
    def _logged(self, channel_id: int) -> int:
        ch = self._by_id.get(channel_id)
        return ch.logged if ch is not None else 0

    def _subscribed(self, client_id: int, channel_id: int) -> None:
        with self._lock:
            c = self._clients.setdefault(client_id, ClientReport(client_id))
            c.subscribed += 1
            c.subscriptions += 1
            self._since[(client_id, channel_id)] = self._logged(channel_id)
            ch = self._by_id.get(channel_id)
            if ch is not None:
                ch.subscribers += 1

    def _unsubscribed(self, client_id: int, channel_id: int) -> None:
        with self._lock:
            start = self._since.pop((client_id, channel_id), None)
            c = self._clients.get(client_id)
            if c is None or start is None:
                return
            c.subscribed -= 1
            c.offered += self._logged(channel_id) - start
            ch = self._by_id.get(channel_id)
            if ch is not None:
                ch.subscribers = max(0, ch.subscribers - 1)

    def report(self) -> LiveReport:
        """What the stream did so far (open subscriptions counted up to now)."""
        with self._lock:
            clients = []
            for cid, c in sorted(self._clients.items()):
                open_ = sum(self._logged(ch) - start for (cl, ch), start in self._since.items() if cl == cid)
                clients.append(ClientReport(cid, c.subscribed, c.subscriptions, c.offered + open_))
        n = self._notices
        with n.lock_:
            registered, full = n.registered, n.outbox_full
        return LiveReport(self.url, sum(c.logged for c in self.channels.values()), registered, full,
                          self.encode_errors, clients, self.dropped)

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Stop the server (its clients are disconnected) and close the channels; safe twice."""
        if self._closed:
            return
        self._closed = True
        server, self._server = self._server, None
        if server is not None:
            if self.watched:
                time.sleep(FLUSH_S)  # the SDK's threads send what was logged last (the final stats)
            # the SDK's stop waits for every client to close; a stalled one holds it for most of a
            # minute: it gets STOP_WAIT_S (the readers' last messages go out meanwhile), then the run
            # goes on and the process's exit ends the connection
            stopping = threading.Thread(target=server.stop, name="rig-live-stop", daemon=True)
            stopping.start()
            stopping.join(STOP_WAIT_S)
            self.stop_timed_out = stopping.is_alive()
        for ch in self.channels.values():
            ch.channel.close()
        logging.getLogger("foxglove").removeHandler(self._notices)

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _cause(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0].removeprefix(f"{type(exc).__name__}: ") if lines else type(exc).__name__
