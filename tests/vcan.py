"""Whether this machine has a usable ``vcan0`` (tests/test_socketcan.py, tests/socketcan/): SocketCAN
in the kernel, the interface there and up; its MTU (72: CAN FD)."""

from __future__ import annotations

import fcntl
import socket
import struct

CHANNEL = "vcan0"
CANFD_MTU = 72
_SIOCGIFFLAGS = 0x8913
_SIOCGIFMTU = 0x8921
_IFF_UP = 0x1
_HOW = (f"modprobe vcan && ip link add dev {CHANNEL} type vcan && ip link set {CHANNEL} mtu 72 up, "
        "or run tests/socketcan/run-in-vm")


def _ifreq(name: str, request: int) -> int:
    """An ``ifreq`` ioctl on *name* in this process's network namespace: the int it returns."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        reply = fcntl.ioctl(s.fileno(), request, struct.pack("16s16x", name.encode()))
    return int(struct.unpack_from("i", reply, 16)[0])


def vcan0_missing() -> str | None:
    """Why the tests cannot use vcan0 here, or None when it is there, up and SocketCAN works."""
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except (OSError, AttributeError) as exc:
        return f"this kernel has no SocketCAN ({exc}); {_HOW}"
    if CHANNEL not in {name for _, name in socket.if_nameindex()}:
        return f"no {CHANNEL} interface here; {_HOW}"
    if not _ifreq(CHANNEL, _SIOCGIFFLAGS) & _IFF_UP:
        return f"{CHANNEL} is down; ip link set {CHANNEL} up"
    return None


def vcan0_mtu() -> int:
    """vcan0's MTU [bytes] (16: classic CAN only, 72: CAN FD)."""
    return _ifreq(CHANNEL, _SIOCGIFMTU)
