"""The SocketCAN tests of this directory skip, with the reason, where there is no usable vcan0
(tests/vcan.py: SocketCAN in the kernel, vcan0 there and up)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from vcan import vcan0_missing


@pytest.fixture(autouse=True)
def _vcan0() -> None:
    reason = vcan0_missing()
    if reason is not None:
        pytest.skip(reason)
