"""The SocketCAN tests of this directory skip, with the reason, where the kernel has no vcan0."""

from __future__ import annotations

import socket

import pytest

CHANNEL = "vcan0"


def vcan0_missing() -> str | None:
    """Why the tests cannot run here, or None."""
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except (OSError, AttributeError) as exc:
        return f"this kernel has no SocketCAN ({exc}); run tests/socketcan/run-in-vm"
    if CHANNEL not in {name for _, name in socket.if_nameindex()}:
        return f"no {CHANNEL} here; run tests/socketcan/run-in-vm"
    return None


@pytest.fixture(autouse=True)
def _vcan0() -> None:
    reason = vcan0_missing()
    if reason is not None:
        pytest.skip(reason)
