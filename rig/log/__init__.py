"""Run log: one self-contained MCAP file per rig run.

* :mod:`rig.log.writer` - :class:`RunLogWriter`, called from the real-time loop.
* :mod:`rig.log.reader` - :func:`read_info`, :func:`iter_messages`, :func:`iter_frames`
  (CAN frames as ``can.Message``), channels, attachments, metadata; recovers what can be
  read from a truncated file (e.g. after SIGKILL).
* :mod:`rig.log.export` - CSV (signals), candump ``-L`` and Vector ASC (frames).
* :mod:`rig.log.can_reader` - :class:`McapReader`, python-can's reader for ``.mcap``
  (``can.LogReader``, ``python -m can.player`` / ``can.logconvert``).
* :mod:`rig.log.records` - the MCAP record layer (opcodes, layouts, record codecs).
* :mod:`rig.log.schemas` - topics, schema names and JSON schemas.
"""

from __future__ import annotations

from rig.log.export import (
    FORMATS,
    candump_line,
    default_output,
    export_asc,
    export_candump,
    export_csv,
    export_log,
)
from rig.log.reader import (
    ChannelInfo,
    ChannelSchema,
    LoggedFrame,
    LogInfo,
    format_info,
    iter_frames,
    iter_logged_frames,
    iter_messages,
    read_attachments,
    read_channels,
    read_info,
    read_metadata,
)
from rig.log.writer import RunLogWriter

__all__ = [
    "FORMATS",
    "ChannelInfo",
    "ChannelSchema",
    "LogInfo",
    "LoggedFrame",
    "RunLogWriter",
    "candump_line",
    "default_output",
    "export_asc",
    "export_candump",
    "export_csv",
    "export_log",
    "format_info",
    "iter_frames",
    "iter_logged_frames",
    "iter_messages",
    "read_attachments",
    "read_channels",
    "read_info",
    "read_metadata",
]
