"""One exception root for the rig, with branches by phase.

Every branch also subclasses the built-in exception that fits, so callers that
only know the standard library still catch the right thing::

    RigError
    ├── ConfigError (ValueError)      rig YAML, parameter files, bindings
    │   └── DbcError                  a DBC that cannot be used by the rig
    ├── CodecError (ValueError)
    │   ├── EncodeError               a value outside its signal's range, unknown choice ...
    │   └── DecodeError               a frame that does not fit its message
    ├── BusError (OSError)            opening / sending on a CAN interface
    ├── LogError (ValueError)         a malformed or unreadable MCAP log
    ├── RunError (RuntimeError)       the loop failed: a node raised, a worker thread died
    └── RxTimeoutError (TimeoutError) an expected message stopped arriving

Messages are one line and name the file/object, the limit and the value, in the
style of cantools: ``Expected signal "X" value greater than or equal to 0 in
message "M", but got -1.``
"""

from __future__ import annotations


class RigError(Exception):
    """Root of every error the rig raises on purpose."""


class ConfigError(RigError, ValueError):
    """A rig configuration, parameter file or binding is invalid."""


class DbcError(ConfigError):
    """A DBC file cannot be loaded or is not fit for rig use."""


class CodecError(RigError, ValueError):
    """Encoding or decoding a CAN frame failed."""


class EncodeError(CodecError):
    """A physical value cannot be encoded (range, choice, missing signal)."""


class DecodeError(CodecError):
    """A frame's payload does not match its message definition."""


class BusError(RigError, OSError):
    """A CAN interface cannot be opened or used."""


class LogError(RigError, ValueError):
    """An MCAP log is malformed or cannot be read/written."""


class RunError(RigError, RuntimeError):
    """The real-time loop stopped because a node, a thread or a limit failed."""


class RxTimeoutError(RigError, TimeoutError):
    """An expected message did not arrive within its timeout."""


__all__ = [
    "BusError",
    "CodecError",
    "ConfigError",
    "DbcError",
    "DecodeError",
    "EncodeError",
    "LogError",
    "RigError",
    "RunError",
    "RxTimeoutError",
]
