"""Watching a running rig: the Foxglove WebSocket live stream (``rig run CONFIG --live``).

:mod:`rig.live.address` parses ``[HOST:]PORT``; :mod:`rig.live.server` holds the foxglove-sdk server,
its channels (the MCAP log's topics and schemas) and what it knows of its clients;
:mod:`rig.live.sink` is the output sink that sends the run's records to it from the loop thread.
"""

from rig.live.address import DEFAULT_HOST, DEFAULT_PORT, LiveAddress, parse_address
from rig.live.server import ClientReport, LiveReport, LiveServer
from rig.live.sink import LiveSink

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "ClientReport", "LiveAddress", "LiveReport", "LiveServer",
           "LiveSink", "parse_address"]
