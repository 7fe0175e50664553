"""Run log: one self-contained MCAP file per rig run.

* :mod:`rig.log.writer` - :class:`RunLogWriter`, called from the real-time loop.
* :mod:`rig.log.reader` - :func:`read_info`, :func:`iter_messages`, attachments, metadata;
  recovers what can be read from a truncated file (e.g. after SIGKILL).
* :mod:`rig.log.export` - CSV (signals), candump ``-L`` and Vector ASC (frames).
* :mod:`rig.log.schemas` - topics, schema names and JSON schemas.
"""

from __future__ import annotations

from rig.log.writer import RunLogWriter

__all__ = ["RunLogWriter"]
