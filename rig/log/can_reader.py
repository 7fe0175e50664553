"""python-can reader plug-in for rig run logs: ``can.LogReader("run.mcap")``.

Registered in ``pyproject.toml`` under the ``can.io.message_reader`` entry-point group as
``.mcap``, which python-can's :func:`can.LogReader` consults for unknown suffixes. So
``python -m can.player run.mcap`` replays a rig run onto any bus and
``python -m can.logconvert run.mcap out.asc`` converts it.

The reader yields the frames of ``/can/rx`` and ``/can/tx`` in log-time order (see
:func:`rig.log.reader.iter_frames`). A truncated log (e.g. the rig was killed) is read as
far as it goes; its problems are collected in :attr:`McapReader.problems` and logged as
warnings on the ``rig.log.can_reader`` logger when the iteration ends.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Generator
from typing import Any

import can
from can.io.generic import MessageReader

from rig.errors import LogError
from rig.log.reader import iter_frames

_logger = logging.getLogger(__name__)


class McapReader(MessageReader):
    """Iterate the CAN frames of a rig MCAP log as :class:`can.Message`.

    ``file`` is the log's path. Extra keyword arguments (python-can's player passes its
    bus options to the reader as well) are accepted and ignored, as python-can's own
    readers do. A missing or non-MCAP file raises :class:`~rig.errors.LogError` (one
    line) here. A context manager; ``stop()`` closes the file and is safe twice.
    """

    def __init__(self, file: str | os.PathLike[str], **kwargs: Any) -> None:
        if not isinstance(file, str | os.PathLike):
            raise LogError(
                f"McapReader needs the path of an MCAP log, got a {type(file).__name__}"
            )
        self.path = os.fspath(file)
        #: one-line problems of a damaged log, filled while iterating
        self.problems: list[str] = []
        self._frames: Generator[can.Message, None, None] | None = iter_frames(
            self.path, problems=self.problems
        )

    def __iter__(self) -> Generator[can.Message, None, None]:
        frames = self._frames
        if frames is None:
            return
        # a for loop, not ``yield from``: dropping this iterator early must leave the
        # frames open for the next iter(reader) (stop() closes them)
        for message in frames:  # noqa: UP028
            yield message
        self._frames = None  # read to the end: the file is closed, report once
        for problem in self.problems:
            _logger.warning("%s", problem)

    def stop(self) -> None:
        """Close the log file; safe to call twice."""
        frames, self._frames = self._frames, None
        if frames is not None:
            frames.close()


__all__ = ["McapReader"]
