"""The ``rig`` command: one module per command, each with ``add_subparser`` (as cantools does).

    rig run CONFIG [--role R ...] [--clock virtual|wall] [--duration S] [--bus SPEC] [--log PATH|--no-log] [--live [HOST:]PORT [--live-wait S]]
    rig monitor [--live [HOST:]PORT | --bus SPEC --dbc FILE ...] [--once S]
    rig replay LOG --bus SPEC|CHANNEL=SPEC ... [--speed X] [--from S] [--to S] [--loop N] [--ids L] [--map OLD=NEW] [--e2e keep|reprotect] [--step] [-o OUT]
    rig dbc check FILE ...
    rig log info FILE
    rig log export FILE --format csv|candump|asc [-o OUT] [--message NAME ...]
    rig test SEQ_OR_DIR... [--role R] [--bus B] [--clock virtual|wall] [--junit X.xml] [--report R.html] [--log-dir DIR] [-k EXPR] [--tag T] [--live [HOST:]PORT [--live-wait S]] [-q]
    rig rt-check [--seconds S] [--rate HZ] [--priority P] [--cpu N] [--no-realtime|--realtime-only] [--hog]
    rig plot FILE [-o OUT.png] [--layout FILE|NAME] [--signal M.S ...] [--node n.port ...] [--from S] [--to S]
    rig --version

Every error the rig raises on purpose is printed as one line ``rig: error: ...`` with exit code 2;
a run that fails (a node raised, a thread died) exits 1 after its log has been closed.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
from collections.abc import Sequence
from types import FrameType

from rig.errors import RigError, RunError

#: command modules of this package, in the order ``rig --help`` lists them
COMMANDS = ("run", "test", "replay", "monitor", "dbc", "log", "plot", "rt-check")
#: exit code when the output's reader closed the pipe before the command finished (128 + SIGPIPE)
EXIT_BROKEN_PIPE = 141


def version_text() -> str:
    """The rig's version and those of the CAN libraries it runs on, one line each."""
    import can
    import cantools

    import rig

    return f"rig (hil-rig) {rig.__version__}\npython-can {can.__version__}\ncantools {cantools.__version__}"


class _VersionAction(argparse.Action):
    """``--version``: print :func:`version_text` and exit 0 (the CAN libraries imported only then;
    argparse's own version action would re-wrap the lines)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS, help: str | None = None) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help=help)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[object] | None,
        option_string: str | None = None,
    ) -> None:
        print(version_text())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rig", description="HIL rig controller: CAN (DBC), real-time loop, MCAP logs.")
    p.add_argument("--version", action=_VersionAction, help="print the versions of the rig, python-can and cantools")
    sub = p.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"rig.cli.{name.replace('-', '_')}").add_subparser(sub)
    return p


EXIT_SIGTERM = 143


class _Terminated(BaseException):
    """SIGTERM outside a run's own handling (loading a big log, say): end like Ctrl-C, exit 143."""


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise _Terminated


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # a run or a replay installs its own handlers while it runs (its log ends complete); before and
    # after, SIGTERM ends the command with one line and 143, through every `finally` on the way
    main_thread = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, _on_sigterm) if main_thread else None
    try:
        return _dispatch(args)
    except _Terminated:
        print("rig: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_SIGTERM
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, old)


def _dispatch(args: argparse.Namespace) -> int:
    try:
        return int(args.func(args))
    except RunError as exc:
        print(f"rig: run failed: {exc}", file=sys.stderr)
        return 1
    except RigError as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rig: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (``| head``): no more output, and not a success we can vouch for
        with contextlib.suppress(OSError, ValueError):  # stdout may be no file (captured)
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    raise SystemExit(main())
