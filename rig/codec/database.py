"""A compiled DBC: :class:`CompiledDatabase` and :func:`compile_database`."""

from __future__ import annotations

import difflib

from cantools.database.can import Database

from rig.codec.message import CompiledMessage, compile_message
from rig.errors import ConfigError


class UnknownMessageError(ConfigError, KeyError):
    """A message name that the database does not have (also a ``KeyError``)."""

    __str__ = Exception.__str__


class CompiledDatabase:
    """All messages of a cantools database, compiled."""

    def __init__(self, db: Database, name: str = "") -> None:
        self.database = db
        self.name = name
        self.messages: list[CompiledMessage] = [compile_message(m) for m in db.messages]
        self._by_name = {m.name: m for m in self.messages}
        self._by_id = {(m.frame_id, m.is_extended_frame): m for m in self.messages}

    def get_message_by_name(self, name: str) -> CompiledMessage:
        """The message ``name``; a one-line ``UnknownMessageError`` (ConfigError, KeyError)."""
        try:
            return self._by_name[name]
        except KeyError:
            pass
        close = difflib.get_close_matches(name, list(self._by_name), n=1)
        hint = f'; did you mean "{close[0]}"?' if close else "."
        where = f'DBC "{self.name}"' if self.name else "the DBC"
        raise UnknownMessageError(f'Unknown message "{name}" in {where}{hint}') from None

    def get_message_by_frame_id(
        self, frame_id: int, is_extended: bool = False
    ) -> CompiledMessage | None:
        """The message with this frame id and frame format, or None."""
        return self._by_id.get((frame_id, bool(is_extended)))

    def __repr__(self) -> str:
        return f"CompiledDatabase({self.name!r}, {len(self.messages)} messages)"


def compile_database(db: Database, *, name: str = "") -> CompiledDatabase:
    """Compile every message of ``db``; ``name`` (e.g. the DBC file name) is used in errors."""
    return CompiledDatabase(db, name)
