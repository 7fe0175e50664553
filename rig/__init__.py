"""HIL rig runtime: DBC contract, codec, bus, clock, real-time loop, MCAP log, CLI.

Submodules are imported lazily so that ``import rig`` stays cheap.
"""

from __future__ import annotations

from rig.errors import (
    BusError,
    CodecError,
    ConfigError,
    DbcError,
    DecodeError,
    EncodeError,
    LogError,
    RigError,
    RunError,
    RxTimeoutError,
)

__version__ = "0.1.0"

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
    "__version__",
]
