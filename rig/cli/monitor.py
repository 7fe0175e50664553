"""``rig monitor``: watch a running rig (its live stream) or a CAN bus in the terminal.

    rig monitor [--live [HOST:]PORT]                 a rig run with --live (default 127.0.0.1:8765)
    rig monitor --bus SPEC --dbc FILE [--dbc ...]    a bus directly, like cantools monitor
    rig monitor ... --once SECONDS                   no screen: one text snapshot after SECONDS

Exit codes: 0 quit with ``q`` (or ``--once`` done); 1 the source cannot be opened (one line on
stderr: bad bus spec, bad DBC, nothing listening at HOST:PORT); 2 usage; 130 Ctrl-C; 143 SIGTERM.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from types import FrameType

from rig.errors import ConfigError
from rig.live.address import DEFAULT_HOST, DEFAULT_PORT, parse_address
from rig.monitor.source import TIMEOUT_CYCLES, Source, SourceError
from rig.monitor.state import MonitorState

EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143
#: --once: at most this long [s]
ONCE_MAX_S = 3600.0


def _address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` of a live stream (rig.live.address's rules; a client needs a port of 1..65535)."""
    try:
        address = parse_address(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--live: ")) from None
    if address.port == 0:
        raise argparse.ArgumentTypeError(f"expected a port in 1..65535, but got 0 in {text!r}.")
    return address.host, address.port


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 < value <= ONCE_MAX_S:
        raise argparse.ArgumentTypeError(f'Expected seconds in (0, {ONCE_MAX_S:g}], but got "{text}".')
    return value


def add_subparser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    m = subparsers.add_parser(
        "monitor", help="watch a running rig (--live) or a CAN bus (--bus, --dbc) in the terminal",
        description="Per message its rate against the DBC cycle time, count, E2E and timeout status, the "
                    "last values with units; node values, loop statistics and events of a live rig. "
                    "Keys: / or f filter, space freeze, c clear counters, q quit.",
        epilog=f"With --bus, a message with a cycle time (GenMsgCycleTime) that was received and is then "
               f"silent for more than {TIMEOUT_CYCLES} cycle times is shown as TIMEOUT; E2E (profile 1) is "
               "checked for messages with <Msg>_CRC and <Msg>_Counter. Frames on ids of no DBC are counted "
               "as unknown ids. Exit codes: 0 quit, 1 the source cannot be opened, 130 Ctrl-C.")
    which = m.add_mutually_exclusive_group()
    which.add_argument("--live", nargs="?", type=_address, const=(DEFAULT_HOST, DEFAULT_PORT),
                       metavar="[HOST:]PORT",
                       help=f"a rig's live stream (rig run CONFIG --live; default {DEFAULT_HOST}:{DEFAULT_PORT})")
    which.add_argument("--bus", metavar="SPEC", help="a CAN bus spec, e.g. socketcan:vcan0 (needs --dbc)")
    m.add_argument("--dbc", action="append", metavar="FILE", help="DBC to decode the bus with (repeat)")
    m.add_argument("--once", type=_seconds, metavar="SECONDS",
                   help="no screen: watch for SECONDS, print one text snapshot, exit (scripts, CI)")
    m.set_defaults(func=_monitor, parser=m)


def _source(args: argparse.Namespace) -> Source:
    if args.bus is not None:
        if not args.dbc:
            args.parser.error("--bus needs at least one --dbc FILE")
        from rig.monitor.bus_source import BusSource

        return BusSource(args.bus, args.dbc)
    if args.dbc:
        args.parser.error("--dbc goes with --bus (a live stream serves its run's DBCs)")
    from rig.monitor.live_client import LiveSource

    host, port = args.live if args.live is not None else (DEFAULT_HOST, DEFAULT_PORT)
    return LiveSource(host, port)


def _monitor(args: argparse.Namespace) -> int:
    source = _source(args)
    if args.once is None and not (sys.stdin.isatty() and sys.stdout.isatty()):
        print("rig monitor: needs a terminal (use --once SECONDS for a text snapshot)", file=sys.stderr)
        return 2
    try:
        source.open()
    except SourceError as exc:
        print(f"rig monitor: {exc}", file=sys.stderr)
        return 1
    with source:
        source.start()
        if args.once is not None:
            return _once(source, args.once)
        return _screen(source)


def _once(source: Source, seconds: float) -> int:
    from rich.console import Console

    from rig.monitor.render import render_screen

    state = MonitorState(source.description)
    stop: list[int] = []

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.append(EXIT_TERMINATED if signum == signal.SIGTERM else EXIT_INTERRUPTED)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        deadline = time.monotonic() + seconds
        while not stop and time.monotonic() < deadline:
            time.sleep(0.05)
            state.apply_all(source.updates.drain(100_000))
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    source.close()
    state.apply_all(source.updates.drain(1_000_000))
    state.dropped = source.updates.dropped
    console = Console(width=160 if not sys.stdout.isatty() else None, soft_wrap=False)
    console.print(render_screen(state.screen(), width=console.width))
    if stop:
        print("rig monitor: interrupted", file=sys.stderr)
        return stop[0]
    return 0


def _screen(source: Source) -> int:
    from rig.monitor.app import MonitorApp

    app = MonitorApp(source)

    def on_signal(signum: int, frame: FrameType | None) -> None:
        code = EXIT_TERMINATED if signum == signal.SIGTERM else EXIT_INTERRUPTED
        app.exit(code, return_code=code)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        result = app.run()
    except KeyboardInterrupt:
        result = EXIT_INTERRUPTED
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    code = app.return_code if app.return_code is not None else (result if isinstance(result, int) else 0)
    if code == EXIT_INTERRUPTED:
        print("rig monitor: interrupted", file=sys.stderr)
    elif code == EXIT_TERMINATED:
        print("rig monitor: terminated (SIGTERM)", file=sys.stderr)
    return int(code)
