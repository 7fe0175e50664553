"""``rig monitor``: watch a running rig (its Foxglove live stream) or a CAN bus in the terminal.

Modules: :mod:`~rig.monitor.source` (the update dataclasses, the queue, the :class:`Source` base),
:mod:`~rig.monitor.live_client` (:class:`LiveSource`, the Foxglove WebSocket client),
:mod:`~rig.monitor.bus_source` (:class:`BusSource`, a bus decoded with DBCs),
:mod:`~rig.monitor.state` (:class:`MonitorState`: what the screen shows, no Textual),
:mod:`~rig.monitor.render` (Rich renderables of a screen), :mod:`~rig.monitor.app` (the Textual app).
"""

from rig.monitor.source import Source, SourceError, UpdateQueue
from rig.monitor.state import MonitorState

__all__ = ["MonitorState", "Source", "SourceError", "UpdateQueue"]
