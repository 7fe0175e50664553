"""``rig replay LOG --bus SPEC``: the frames of any CAN log back onto a bus with timing fidelity.

    rig replay LOG [--bus SPEC | --bus CHANNEL=SPEC ...] [--format F] [--speed X] [--from S]
                   [--to S] [--loop N] [--skip-gaps S] [--ids L] [--exclude-ids L]
                   [--map OLD=NEW ...] [--role R ...] [--sender NODE ...] [--message NAME ...]
                   [--dbc FILE ...] [--e2e keep|reprotect] [--step] [--wait MODE] [-o OUT]
                   [--quiet]

What is sent and when: :mod:`rig.replay.select` (filters, ``--speed``, ``--skip-gaps``,
``--loop``, 0 = forever); what each frame carries: :mod:`rig.replay.rewrite` (``--map``,
``--e2e``); how it is sent: :mod:`rig.replay.player` (one absolute schedule, ``--wait``, the
``-o`` log). DBCs: the ``--dbc`` files, else the DBCs attached to a rig log, else none (then
``--sender`` and ``--e2e reprotect`` are errors). ``--step``: one frame per key (Enter from a pipe,
any key on a terminal; ``q`` quits, which counts as an interrupted run).

Exit codes: 0 every frame sent; 1 some frames failed to send, the log was damaged (each problem
a warning line, capped) or the output log failed; 2 bad input (one line ``rig: error: ...``);
130 / 143 SIGINT / SIGTERM (and 130 for a ``q`` in step mode), the ``-o`` log complete.
``--against CONFIG`` / ``--controller CONFIG`` replay a bench log against the models instead
(:mod:`rig.replay.against`).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rig.errors import ConfigError, DbcError, LogError

if TYPE_CHECKING:
    from rig.replay.player import Player
    from rig.replay.timing import ReplayTiming

#: exit codes of a replay ended by a signal or a quit in step mode
EXIT_STOPPED = {"SIGINT": 130, "SIGTERM": 143, "quit": 130}


def _add_against_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of model and controller replay on ``rig replay``'s parser."""
    g = parser.add_argument_group("replay against models or a controller")
    mode = g.add_mutually_exclusive_group()
    mode.add_argument("--against", metavar="CONFIG",
                      help="drive the config's plant models with the log's ECU frames and compare their outputs")
    mode.add_argument("--controller", metavar="CONFIG",
                      help="drive the config's controller with the log's sensor frames and compare its commands")
    g.add_argument("--roles", action="append", metavar="ROLE[,ROLE]",
                   help='live roles, comma-separated or repeated (default: --against "plant", '
                        "--controller the other roles)")
    g.add_argument("--limits", metavar="L.yaml", help="limits per signal and metric (rmse, max_error, delay_s, steady_state)")
    g.add_argument("--signal-map", metavar="MAP.yaml", help="the LOG is a DAQ CSV: its columns' signals (YAML)")
    g.add_argument("--param", action="append", default=[], metavar="NODE.NAME=VALUE",
                   help="override a node parameter for the replay (repeat), e.g. fms.pph_per_volt=200")
    g.add_argument("--junit", metavar="X.xml", help="write JUnit XML")
    g.add_argument("--report", metavar="R.html", help="write the HTML report with logged/simulated overlays")


def add_subparser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "replay", help="replay the frames of a CAN log onto a bus (MCAP, ASC, BLF, TRC, candump, CSV)",
        description="Replay the frames of a CAN log onto a bus with the log's timing, or a logged "
                    "bench test against the models (--against) or a controller (--controller).",
    )
    p.add_argument("log", help="the log: rig MCAP, .asc, .blf, .trc, candump -L .log, python-can .csv")
    _add_against_arguments(p)
    p.add_argument("--bus", action="append", metavar="SPEC|CHANNEL=SPEC",
                   help="where to send: one bus spec (e.g. socketcan:vcan0), or CHANNEL=SPEC per log "
                        "channel (a rig log's role, an ASC channel 1); repeatable")
    p.add_argument("--format", help="the log's format when its suffix does not tell "
                                    "(mcap, asc, blf, trc, candump, csv, mf4)")
    p.add_argument("--speed", default="1", help="time scale: 2 = twice as fast (default 1)")
    p.add_argument("--from", dest="t_from", metavar="S", help="start at this log time [s from the log start]")
    p.add_argument("--to", dest="t_to", metavar="S", help="stop before this log time [s from the log start]")
    p.add_argument("--loop", default="1", metavar="N", help="passes over the log (default 1; 0 = forever)")
    p.add_argument("--skip-gaps", metavar="S", help="shorten every silence longer than S seconds to S")
    p.add_argument("--ids", metavar="LIST", help="only these ids, e.g. 0x100,0x200-0x2FF")
    p.add_argument("--exclude-ids", metavar="LIST", help="never these ids")
    p.add_argument("--map", action="append", metavar="OLD=NEW", help="send frames of id OLD as NEW (repeatable)")
    p.add_argument("--role", "--channel", dest="channels", action="append", metavar="NAME",
                   help="only frames of this log channel (a rig log's role); repeatable")
    p.add_argument("--sender", action="append", metavar="NODE",
                   help="only frames of DBC messages this node sends (needs DBCs); repeatable")
    p.add_argument("--message", dest="messages", action="append", metavar="NAME",
                   help="only frames of this DBC message; repeatable")
    p.add_argument("--dbc", action="append", metavar="FILE",
                   help="DBC file(s) (default: the DBCs attached to a rig log)")
    p.add_argument("--e2e", choices=("keep", "reprotect"), default="keep",
                   help="keep the logged E2E (counters continue across loops; default) or renew it")
    p.add_argument("--step", action="store_true", help="one frame per keypress (q quits)")
    p.add_argument("--wait", choices=("sleep_spin", "spin", "sleep"), default="sleep_spin",
                   help="how to wait for each frame's time (default sleep_spin)")
    p.add_argument("-o", "--output", metavar="OUT.mcap",
                   help="log what was sent (MCAP; with --against/--controller: the replay run's log)")
    p.add_argument("-q", "--quiet", action="store_true", help="no header, no timing report")
    p.set_defaults(func=_run)


def _number(text: str | None, option: str, *, integer: bool = False) -> float | None:
    if text is None:
        return None
    try:
        value = int(text, 10) if integer else float(text)
    except ValueError:
        kind = "an integer" if integer else "a number"
        raise ConfigError(f'{option}: Expected {kind}, but got "{text}".') from None
    if not integer and not math.isfinite(value):
        raise ConfigError(f'{option}: Expected a finite number, but got "{text}".')
    return value


def _load_databases(args: argparse.Namespace, fmt: str) -> tuple[list[Any], dict[str, bytes]]:
    """The DBCs (cantools databases) and their bytes (attached to the -o log as dbc/<name>)."""
    from rig.dbc import load_dbc

    databases: list[Any] = []
    files: dict[str, bytes] = {}
    if args.dbc:
        for path in args.dbc:
            databases.append(load_dbc(path))  # DbcError: rig: error: ..., exit 2
            with contextlib.suppress(OSError):
                files[Path(path).name] = Path(path).read_bytes()
        return databases, files
    if fmt != "mcap":
        return databases, files
    from rig.replay.source import attached_dbcs

    try:
        attached = attached_dbcs(args.log)
    except LogError:
        return databases, files
    with tempfile.TemporaryDirectory(prefix="rig-replay-dbc-") as tmp:
        for name, data in attached.items():
            path = Path(tmp) / Path(name).name
            path.write_bytes(data)
            try:
                databases.append(load_dbc(path))
            except DbcError as exc:
                _warning(f"{args.log}: attached DBC {name!r} cannot be used: {exc}")
                continue
            files[Path(name).name] = data
    return databases, files


def _warning(text: str) -> None:
    print(f"rig replay: warning: {text}", file=sys.stderr, flush=True)


#: frame-replay options (dest, option, default) that mean nothing to a replay against the models
_PLAYER_ONLY: tuple[tuple[str, str, Any], ...] = (("bus", "--bus", None), ("speed", "--speed", "1"), ("t_from", "--from", None),
                ("t_to", "--to", None), ("loop", "--loop", "1"), ("skip_gaps", "--skip-gaps", None),
                ("ids", "--ids", None), ("exclude_ids", "--exclude-ids", None), ("map", "--map", None),
                ("channels", "--role", None), ("sender", "--sender", None), ("messages", "--message", None),
                ("dbc", "--dbc", None), ("e2e", "--e2e", "keep"), ("step", "--step", False),
                ("wait", "--wait", "sleep_spin"))
#: model-replay options that mean nothing to a frame replay onto a bus
_AGAINST_ONLY: tuple[tuple[str, str, Any], ...] = (("roles", "--roles", None), ("limits", "--limits", None), ("signal_map", "--signal-map", None),
                 ("param", "--param", []), ("junit", "--junit", None), ("report", "--report", None))


def _refuse(args: argparse.Namespace, options: tuple[tuple[str, str, Any], ...], mode: str) -> None:
    for dest, option, default in options:
        if getattr(args, dest, default) not in (default, None):
            raise ConfigError(f"{option}: Expected no {option} {mode}, but got one.")


def _run(args: argparse.Namespace) -> int:
    if args.against or args.controller:
        _refuse(args, _PLAYER_ONLY, "with --against/--controller (the log drives the models in virtual time)")
        from rig.replay.against import run_cli

        return run_cli(args)
    _refuse(args, _AGAINST_ONLY, "without --against/--controller")
    return run_replay(args)


def _run_with_progress(player: Player) -> ReplayTiming:
    """``player.run()`` with a progress line on stdout (a terminal), drawn by its own thread from
    what the player counts anyway (:class:`rig.cli.progress.ReplayProgress`); cleared when the
    run ends, before the timing report. Warnings (stderr) clear the line first."""
    from rig.cli.progress import ProgressLine, ReplayProgress

    progress = ReplayProgress(player)
    with ProgressLine(sys.stdout, progress.render, name="rig-replay-progress") as line:
        warn = player.warn

        def warn_below_the_line(text: str) -> None:
            line.clear()
            warn(text)

        player.warn = warn_below_the_line
        return player.run()


def run_replay(args: argparse.Namespace) -> int:
    """``rig replay LOG --bus ...`` (see the module docstring for the exit codes)."""
    from rig.log.reader import cap_problems
    from rig.replay.player import OpenedTargets, Player, parse_targets
    from rig.replay.rewrite import FrameRewriter
    from rig.replay.select import Selection, make_schedule, parse_id_map, parse_ids, select
    from rig.replay.source import format_for, load_frames

    if not args.bus:
        raise ConfigError("--bus: Expected where to send (a bus spec such as socketcan:vcan0, or "
                          "CHANNEL=SPEC), but got none.")
    targets = parse_targets(args.bus)
    speed = _number(args.speed, "--speed")
    loops = _number(args.loop, "--loop", integer=True)
    skip = _number(args.skip_gaps, "--skip-gaps")
    t_from = _number(args.t_from, "--from")
    t_to = _number(args.t_to, "--to")
    assert speed is not None and loops is not None
    selection = Selection(
        start_s=t_from, stop_s=t_to,
        ids=None if args.ids is None else parse_ids(args.ids),
        exclude_ids=frozenset() if args.exclude_ids is None else parse_ids(args.exclude_ids, option="--exclude-ids"),
        channels=None if not args.channels else frozenset(args.channels),
        senders=None if not args.sender else frozenset(args.sender),
        messages=None if not args.messages else frozenset(args.messages),
    )
    id_map = parse_id_map(args.map or [])
    if args.output is not None and Path(args.output).resolve() == Path(args.log).resolve():
        raise ConfigError(f"-o {args.output}: Expected an output log other than the replayed log.")
    fmt = format_for(args.log, args.format)  # LogError: rig: error: ..., exit 2
    databases, dbc_files = _load_databases(args, fmt)
    if args.e2e == "reprotect" and not databases:
        raise ConfigError("--e2e reprotect: needs DBCs (--dbc FILE, or a rig log with DBC attachments), "
                          "but got none.")
    table = load_frames(args.log, fmt=fmt)
    checked = FrameRewriter(databases, e2e=args.e2e, id_map=id_map)  # ConfigError: a map E2E cannot follow
    index = select(table, selection, databases)
    if not len(index):
        raise ConfigError(f"{args.log}: Expected frames to replay, but none of the log's {len(table)} "
                          "frames passes the selection (--from/--to, --ids, --role, --sender, --message).")
    schedule = make_schedule(table, index, speed=speed, loops=int(loops), skip_gaps_s=skip, start_s=t_from)
    problems = list(table.problems)
    for text in checked.warnings:
        _warning(text)
    # every frame out as logged (no map, E2E kept, one pass, no names to log): nothing between a
    # frame's deadline and its send but the send
    as_logged = not id_map and args.e2e == "keep" and int(loops) == 1 and not (args.output and databases)
    rewriter = None if as_logged else checked
    options = {
        "format": fmt, "speed": f"{speed:g}", "loop": str(int(loops)), "from": str(t_from or 0),
        "to": "" if t_to is None else str(t_to), "skip_gaps": "" if skip is None else str(skip),
        "ids": args.ids or "", "exclude_ids": args.exclude_ids or "", "map": ",".join(args.map or []),
        "roles": ",".join(args.channels or []), "senders": ",".join(args.sender or []),
        "messages": ",".join(args.messages or []), "dbc": ",".join(dbc_files),
    }
    with OpenedTargets(targets) as opened, Player(
        table, schedule, opened.targets, rewriter=rewriter, log_path=args.output, wait=args.wait,
        step=args.step, metadata=options, attachments={f"dbc/{k}": v for k, v in dbc_files.items()},
    ) as player:
        if not args.quiet:
            passes = "forever" if schedule.repeat else f"x {schedule.loops}"
            print(f"rig replay: {args.log} ({fmt}): {schedule.pass_frames} of {len(table)} frames "
                  f"{passes}, speed {speed:g}, to {', '.join(str(t.spec) if t.channel is None else f'{t.channel}={t.spec}' for t in targets)}",
                  flush=True)
        if args.quiet or args.step or not sys.stdout.isatty():
            timing = player.run()
        else:
            timing = _run_with_progress(player)
    if not args.quiet:
        print(timing.format())
        if args.output is not None:
            print(f"log: {args.output}")
    for problem in cap_problems(problems):
        _warning(problem)
    code = EXIT_STOPPED.get(timing.stopped_by)
    if code is not None:
        print(f"rig replay: interrupted ({timing.stopped_by})" + ("; the log is complete" if args.output else ""),
              file=sys.stderr, flush=True)
        return code
    if timing.stopped_by != "end" or timing.frames_failed or problems:
        return 1
    return 0
