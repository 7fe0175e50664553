"""``--live [HOST:]PORT``, ``--live-wait S`` and ``--live-backlog N``: the live-stream options of ``rig run``
and ``rig test``."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Final

from rig.errors import ConfigError
from rig.live.address import DEFAULT_HOST, DEFAULT_PORT, LiveAddress, parse_address

DEFAULT_LIVE: Final = f"{DEFAULT_HOST}:{DEFAULT_PORT}"
DEFAULT_BACKLOG: Final = 4096
MAX_BACKLOG: Final = 1_000_000
MAX_WAIT_S: Final = 86_400.0
#: ``rig test --live-wait``: how long a case whose rig adds channels waits for a watching client
#: to subscribe one of them [s] (a client that shows none of them costs the case this once)
LATE_WAIT_S: Final = 2.0


def add_live_arguments(parser: argparse.ArgumentParser, what: str, first: str) -> None:
    """The options, in a group of their own; ``what`` is what is streamed ("the run", "each case"),
    ``first`` what ``--live-wait`` waits before ("the first cycle", "the first case")."""
    lv = parser.add_argument_group("live stream", f"watch {what} while it runs: Foxglove (Open connection -> "
                                   "Foxglove WebSocket) or rig monitor --live")
    lv.add_argument("--live", nargs="?", const="", metavar="[HOST:]PORT",
                    help="serve the channels of the MCAP log on a Foxglove WebSocket, default "
                         f"{DEFAULT_LIVE}; a host other than loopback must be named (e.g. 0.0.0.0:8765): "
                         "the stream has no authentication")
    lv.add_argument("--live-wait", type=float, metavar="S",
                    help=f"before {first}, wait up to S seconds for a client to subscribe (a "
                         "virtual-time run is over before Foxglove has connected)")
    lv.add_argument("--live-backlog", type=int, default=DEFAULT_BACKLOG, metavar="N",
                    help="messages kept per client before a client that falls behind loses its oldest "
                         f"(default {DEFAULT_BACKLOG})")


def live_address(args: argparse.Namespace) -> LiveAddress | None:
    """Where ``--live`` listens (None without it); ConfigError (one line) for a bad address, backlog or
    wait, or a wait without ``--live``."""
    if args.live is None:
        if args.live_wait is not None:
            raise ConfigError("--live-wait: there is no live stream to wait on; expected --live with it.")
        return None
    if not 1 <= args.live_backlog <= MAX_BACKLOG:
        raise ConfigError(f"--live-backlog: expected a number of messages in 1..{MAX_BACKLOG}, "
                          f"but got {args.live_backlog}.")
    wait = args.live_wait
    if wait is not None and not 0 < wait <= MAX_WAIT_S:
        raise ConfigError(f"--live-wait: expected seconds greater than 0 and at most {MAX_WAIT_S:g}, but got {wait}.")
    return parse_address(args.live or DEFAULT_LIVE)


def live_line(url: str, address: LiveAddress) -> str:
    """What ``rig run`` / ``rig test`` print when the stream listens: where, and who can watch."""
    if address.loopback:
        who = "no authentication: any user of this machine can watch"
    else:
        who = f"no authentication: anyone who can reach {address.host} port {address.port} can watch"
    return f"live: {url} (Foxglove WebSocket); {who}"


def wait_for_a_client(wait: Callable[[float], bool], seconds: float) -> bool:
    """``--live-wait S``: says so, waits with ``wait`` (a server's ``wait_for_client``); says when
    no client came."""
    print(f"live: waiting up to {seconds:g} s for a client", flush=True)
    if wait(seconds):
        return True
    print(f"live: no client after {seconds:g} s; running", flush=True)
    return False
