"""One side of a two-process udp_multicast exchange, run by tests/test_netns.py.

Usage: ``python tests/_netns_peer.py NAME PEER COUNT [SPEC]`` inside a private
network namespace (rig.netns.run_in_netns). NAME and PEER are single letters.

The peer sends COUNT data frames and expects COUNT data frames from PEER. UDP
multicast does not guarantee delivery, so the exchange has a flow control:
each frame reports how many of the peer's data frames arrived, and a side never
gets more than WINDOW frames ahead of what the peer has confirmed. Nothing is
sent before a status frame from the peer proves its socket has joined the group.

Data frames alternate classical CAN (8 bytes, standard id) and CAN FD (64 bytes,
extended id, bit-rate switch) when the bus is FD. Payload: seq (2 bytes), the
sender's receive count (2 bytes), then ``(seq + i) & 0xFF``. Prints one JSON line.
"""

from __future__ import annotations

import json
import sys
import time

import can

from rig.bus import RigBus, open_bus

WINDOW = 64
STATUS_ID = 0x7F0
TIMEOUT_S = 12.0


def data_ids(name: str) -> tuple[int, int]:
    """(standard id, extended id) of the data frames *name* sends."""
    base = ord(name) & 0x3F
    return 0x100 + base, 0x1A000000 + base


def payload(seq: int, rx: int, size: int) -> bytes:
    head = seq.to_bytes(2, "big") + rx.to_bytes(2, "big")
    return head + bytes((seq + i) & 0xFF for i in range(4, size))


def main(argv: list[str]) -> int:
    name, peer, count = argv[0], argv[1], int(argv[2])
    spec = argv[3] if len(argv) > 3 else "udp_multicast:239.74.163.2 fd=true"
    my_std, my_ext = data_ids(name)
    peer_std, peer_ext = data_ids(peer)
    peer_status = STATUS_ID + (ord(peer) & 0xF)
    my_status = STATUS_ID + (ord(name) & 0xF)

    with open_bus(spec) as bus:
        stats = exchange(bus, count, my_std, my_ext, peer_std, peer_ext, my_status, peer_status)
        stats["own_dropped"] = bus.own_frames_dropped
        stats["is_fd"] = bus.is_fd
    print(json.dumps(stats))
    return 0


def exchange(
    bus: RigBus,
    count: int,
    my_std: int,
    my_ext: int,
    peer_std: int,
    peer_ext: int,
    my_status: int,
    peer_status: int,
) -> dict[str, object]:
    sent = rx = peer_rx = sent_total = 0
    seen_peer = False
    got: set[int] = set()
    bad = dup = own_seen = fd_rx = 0
    first_data: float | None = None
    last_status = 0.0
    start = time.monotonic()
    deadline = start + TIMEOUT_S

    def status() -> None:
        nonlocal sent_total
        bus.send(
            can.Message(arbitration_id=my_status, is_extended_id=False, data=rx.to_bytes(2, "big"))
        )
        sent_total += 1

    def handle(msg: can.Message) -> None:
        nonlocal rx, peer_rx, seen_peer, bad, dup, own_seen, fd_rx
        ident = msg.arbitration_id
        if ident == peer_status:
            seen_peer = True
            peer_rx = max(peer_rx, int.from_bytes(msg.data[0:2], "big"))
        elif ident in (peer_std, peer_ext):
            seen_peer = True
            seq = int.from_bytes(msg.data[0:2], "big")
            peer_rx = max(peer_rx, int.from_bytes(msg.data[2:4], "big"))
            if bytes(msg.data) != payload(seq, int.from_bytes(msg.data[2:4], "big"), len(msg.data)):
                bad += 1
            if seq in got:
                dup += 1
            got.add(seq)
            rx = len(got)
            fd_rx += msg.is_fd
        elif ident in (my_std, my_ext, my_status):
            own_seen += 1

    while time.monotonic() < deadline:
        for msg in bus.drain():
            handle(msg)
        if rx >= count and peer_rx >= count:
            break
        if seen_peer and sent < count and sent - peer_rx < WINDOW:
            if first_data is None:
                first_data = time.monotonic()
            fd = bus.is_fd and sent % 2 == 1
            bus.send(
                can.Message(
                    arbitration_id=my_ext if fd else my_std,
                    is_extended_id=fd,
                    is_fd=fd,
                    bitrate_switch=fd,
                    data=payload(sent, rx, 64 if fd else 8),
                )
            )
            sent += 1
            sent_total += 1
            continue
        now = time.monotonic()
        if now - last_status > 0.005:
            status()
            last_status = now
        waited = bus.recv(0.002)
        if waited is not None:
            handle(waited)
    elapsed = time.monotonic() - (first_data or start)
    # tell the peer our final receive count, a few times
    for _ in range(3):
        status()
        for msg in bus.drain():
            handle(msg)
        time.sleep(0.01)
    return {
        "sent": sent,
        "sent_total": sent_total,
        "received": rx,
        "peer_confirmed": peer_rx,
        "bad_payload": bad,
        "duplicates": dup,
        "own_seen": own_seen,
        "fd_received": fd_rx,
        "elapsed_s": elapsed,
    }


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
