"""A Foxglove WebSocket client written against the published protocol, independent of the rig's code.

The protocol (github.com/foxglove/ws-protocol, ``docs/spec.md``): text frames are JSON control
messages with an ``op``: the server sends ``serverInfo``, then ``advertise`` (``channels``: id, topic,
encoding, schemaName, schema, schemaEncoding), later ``advertise`` / ``unadvertise``; the client
sends ``subscribe`` (``subscriptions``: id, channelId), ``unsubscribe`` and ``fetchAsset`` (uri,
requestId). Binary frames start with an opcode byte: 0x01 Message Data (uint32 LE subscription id,
uint64 LE log time [ns], payload), 0x04 Fetch Asset Response (uint32 LE request id, uint8 status 0 =
ok, uint32 LE error length, error text, data). The spec names the subprotocol
``foxglove.websocket.v1``; the foxglove-sdk server answers ``foxglove.sdk.v1``: offered both, as the
Foxglove app does.

Used by the live-stream tests (in the test process) and by ``bench/bench_live.py`` as a separate
process: ``python tests/foxglove_client.py URL --mode read|stall --out RESULT.json`` (it writes
``RESULT.json.ready`` once subscribed; a stalled client reads nothing until its stdin is closed).
"""

from __future__ import annotations

import argparse
import json
import socket
import struct
import sys
import time
from dataclasses import dataclass, field
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
OP_MESSAGE_DATA = 0x01
OP_FETCH_ASSET_RESPONSE = 0x04


@dataclass
class Advertised:
    id: int
    topic: str
    encoding: str
    schema_name: str
    schema: str
    schema_encoding: str


@dataclass
class Received:
    topic: str
    log_time_ns: int
    payload: bytes


@dataclass
class Client:
    """One connection: its channels as advertised, what it subscribed, what it received."""

    ws: ClientConnection
    server_info: dict[str, Any]
    channels: dict[int, Advertised] = field(default_factory=dict)
    first_advertise: list[str] = field(default_factory=list)  # topics of the first advertise
    subscriptions: dict[int, int] = field(default_factory=dict)  # subscription id -> channel id
    received: list[Received] = field(default_factory=list)
    assets: dict[int, tuple[int, str, bytes]] = field(default_factory=dict)  # request -> status, error, data
    closed: str = ""
    subscribes_new: bool = False  # subscribe channels advertised after the first subscribe_all

    @classmethod
    def connect(cls, url: str, *, timeout_s: float = 20.0, rcvbuf: int | None = None) -> Client:
        """Connect to a listening server (its URL is printed once it listens), read serverInfo and the
        first advertise."""
        sock = None
        if rcvbuf is not None:  # a small receive buffer: a stalled client fills up soon
            host, port = url.removeprefix("ws://").rsplit(":", 1)
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)  # before connect: the window
            sock.connect((host, int(port)))
        ws = connect(url, subprotocols=SUBPROTOCOLS, sock=sock, max_size=None, open_timeout=timeout_s)
        ws.__enter__()  # the connection as a context (closed by close())
        info = json.loads(ws.recv(timeout=5))
        assert info["op"] == "serverInfo", info
        client = cls(ws, info)
        while not client.channels:
            client.handle(ws.recv(timeout=5))
        client.first_advertise = sorted(c.topic for c in client.channels.values())
        return client

    def handle(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg["op"] == "advertise":
                for c in msg["channels"]:
                    self.channels[c["id"]] = Advertised(c["id"], c["topic"], c["encoding"], c["schemaName"],
                                                        c["schema"], c.get("schemaEncoding", ""))
                if self.subscribes_new and self.subscriptions:  # a late advertise: as Foxglove does
                    self.subscribe_all()
            elif msg["op"] == "unadvertise":
                for cid in msg["channelIds"]:
                    self.channels.pop(cid, None)
            return
        op = frame[0]
        if op == OP_MESSAGE_DATA:
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            topic = self.channels[self.subscriptions[sub]].topic
            self.received.append(Received(topic, log_time, bytes(frame[13:])))
        elif op == OP_FETCH_ASSET_RESPONSE:
            request, status, n = struct.unpack_from("<IBI", frame, 1)
            error = frame[10:10 + n].decode()
            self.assets[request] = (status, error, bytes(frame[10 + n:]))

    def subscribe_all(self) -> None:
        """Subscribe every advertised channel not subscribed yet (subscription id = channel id)."""
        subs = [{"id": cid, "channelId": cid} for cid in sorted(self.channels) if cid not in self.subscriptions]
        self.subscriptions.update({cid: cid for cid in self.channels})
        if subs:
            self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def fetch_asset(self, uri: str, request_id: int) -> None:
        self.ws.send(json.dumps({"op": "fetchAsset", "uri": uri, "requestId": request_id}))

    def read_for(self, seconds: float) -> None:
        """Receive for ``seconds`` (what comes in that time)."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                self.handle(self.ws.recv(timeout=left))
            except TimeoutError:
                return

    def read_until_closed(self, timeout_s: float = 60.0) -> None:
        """Receive until the server closes the connection (the run ended) or ``timeout_s`` of silence."""
        try:
            while True:
                self.handle(self.ws.recv(timeout=timeout_s))
        except ConnectionClosed as exc:
            self.closed = f"closed {exc.rcvd.code if exc.rcvd else ''}"
        except TimeoutError:
            self.closed = "timeout"

    def close(self) -> None:
        self.ws.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url")
    ap.add_argument("--mode", choices=("read", "stall"), default="read")
    ap.add_argument("--out", required=True)
    ap.add_argument("--rcvbuf", type=int, help="SO_RCVBUF of the socket [bytes]")
    args = ap.parse_args()
    client = Client.connect(args.url, rcvbuf=args.rcvbuf)
    client.subscribe_all()
    with open(args.out + ".ready", "w"):
        pass
    if args.mode == "stall":  # read nothing until the bench closes our stdin (the run is over)
        sys.stdin.read()
    client.read_until_closed()
    per_topic: dict[str, int] = {}
    for r in client.received:
        per_topic[r.topic] = per_topic.get(r.topic, 0) + 1
    with open(args.out, "w") as f:
        json.dump({"received": len(client.received), "per_topic": per_topic, "closed": client.closed}, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
