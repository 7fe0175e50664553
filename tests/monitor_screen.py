"""A helper of the rig monitor tests: feed a source's updates into the screen state until it shows something."""

from __future__ import annotations

import time
from collections.abc import Callable

from rig.monitor.source import Source
from rig.monitor.state import MonitorState, Screen


def wait_screen(source: Source, state: MonitorState, until: Callable[[Screen], bool], timeout: float = 10.0) -> Screen:
    """The first screen for which ``until`` holds; AssertionError with the last screen after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while True:
        state.apply_all(source.updates.drain(100_000))
        screen = state.screen()
        if until(screen):
            return screen
        left = deadline - time.monotonic()
        if left <= 0 or not source.updates.wait(left):  # blocks until the source queues more
            raise AssertionError(f"never reached; screen: {screen}")
