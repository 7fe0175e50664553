"""``[HOST:]PORT`` of the live stream: loopback unless a host is named."""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from typing import Final

from rig.errors import ConfigError

DEFAULT_HOST: Final = "127.0.0.1"
DEFAULT_PORT: Final = 8765


@dataclass(frozen=True)
class LiveAddress:
    """Where the live stream listens. ``port`` 0: a free port the system picks."""

    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    @property
    def loopback(self) -> bool:
        """Only this machine can connect."""
        if self.host == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False


def parse_address(text: str, *, what: str = "--live") -> LiveAddress:
    """``8765``, ``127.0.0.1:8765``, ``0.0.0.0:8765``, ``[::1]:8765`` or ``""`` (the default);
    ConfigError naming ``what`` otherwise. A host other than loopback must be written out: a bare
    port always means 127.0.0.1."""
    text = text.strip()
    if not text:
        return LiveAddress()
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = DEFAULT_HOST, text
    elif host.startswith("["):
        if not host.endswith("]"):
            raise ConfigError(f"{what}: expected [HOST:]PORT, but got {text!r}.")
        host = host[1:-1]
    elif ":" in host:
        raise ConfigError(f"{what}: an IPv6 host goes in brackets ([::1]:8765), but got {text!r}.")
    if not host:
        raise ConfigError(f"{what}: expected [HOST:]PORT, but got {text!r}.")
    try:
        port = int(port_text)
    except ValueError:
        raise ConfigError(f"{what}: expected a port number, but got {port_text!r}.") from None
    if not 0 <= port <= 65535:
        raise ConfigError(f"{what}: expected a port in 0..65535, but got {port}.")
    return LiveAddress(host, port)
