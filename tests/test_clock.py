from __future__ import annotations

import pytest

from rig.clock import VirtualClock, WallClock, make_clock
from rig.errors import ConfigError


def test_virtual_clock_jumps_to_deadlines() -> None:
    c = VirtualClock()
    assert c.now_ns() == 0
    assert c.sleep_until(1_000_000) == 1_000_000
    assert c.sleep_until(500) == 1_000_000  # a past deadline returns at once, time never goes back
    c.advance(5)
    assert c.now_ns() == 1_000_005
    assert c.epoch_ns(0) == VirtualClock().epoch_ns(0)


def test_wall_clock_never_wakes_early() -> None:
    for mode in ("sleep_spin", "spin", "sleep"):
        c = WallClock(mode=mode)  # type: ignore[arg-type]
        for _ in range(20):
            deadline = c.now_ns() + 200_000
            assert c.sleep_until(deadline) >= deadline


def test_clock_errors() -> None:
    with pytest.raises(ConfigError, match='"bogus"'):
        make_clock("bogus")
    with pytest.raises(ConfigError, match="spin margin"):
        WallClock(spin_margin_ns=-1)
