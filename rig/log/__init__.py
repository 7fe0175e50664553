"""Run log: one self-contained MCAP file per rig run.

* :mod:`rig.log.writer` - :class:`RunLogWriter`, called from the real-time loop.
* :mod:`rig.log.reader` - :func:`read_info`, :func:`iter_messages`, attachments, metadata;
  recovers what can be read from a truncated file (e.g. after SIGKILL).
* :mod:`rig.log.export` - CSV (signals), candump ``-L`` and Vector ASC (frames).
* :mod:`rig.log.schemas` - topics, schema names and JSON schemas.
"""

from __future__ import annotations

from rig.log.export import export_asc, export_candump, export_csv, main_export
from rig.log.reader import (
    ChannelInfo,
    LogInfo,
    format_info,
    iter_messages,
    main_info,
    read_attachments,
    read_info,
    read_metadata,
)
from rig.log.writer import RunLogWriter

__all__ = [
    "ChannelInfo",
    "LogInfo",
    "RunLogWriter",
    "export_asc",
    "export_candump",
    "export_csv",
    "format_info",
    "iter_messages",
    "main_export",
    "main_info",
    "read_attachments",
    "read_info",
    "read_metadata",
]
