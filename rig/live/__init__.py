"""Watching a running rig: the Foxglove WebSocket live stream (``rig run CONFIG --live``).

:mod:`rig.live.address` parses ``[HOST:]PORT``; :mod:`rig.live.server` holds the foxglove-sdk server,
its channels (the MCAP log's topics and schemas) and what it knows of its clients;
:mod:`rig.live.sink` is the output sink that takes the run's records from the loop thread.
The server and the sink load foxglove-sdk on first use (``rig.live.LiveSink``), not with the package:
the CLI's other commands do not pay for it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from rig.live.address import DEFAULT_HOST, DEFAULT_PORT, LiveAddress, parse_address

if TYPE_CHECKING:
    from rig.live.server import ClientReport, LiveError, LiveReport, LiveServer
    from rig.live.sink import LiveSink

_LAZY = {"ClientReport": "rig.live.server", "LiveError": "rig.live.server", "LiveReport": "rig.live.server",
         "LiveServer": "rig.live.server", "LiveSink": "rig.live.sink"}

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "ClientReport", "LiveAddress", "LiveError", "LiveReport",
           "LiveServer", "LiveSink", "parse_address"]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'rig.live' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
