"""``rig run CONFIG``: bind a rig config into a run plan and run it (``--describe``: print the plan)."""

from __future__ import annotations

import argparse
import dataclasses
import math
from typing import TYPE_CHECKING, Any

from rig.cli.live_options import add_live_arguments, live_address, live_line, wait_for_a_client
from rig.errors import BusError, ConfigError

if TYPE_CHECKING:
    from rig.binding import RunPlan
    from rig.live import LiveSink
    from rig.realtime import RealtimeSettings
    from rig.replay.feed import ReplayFeed
    from rig.sinks import Sink

#: exit codes of a run ended by a signal (128 + the signal's number), as shells report them
EXIT_SIGNAL = {"SIGINT": 130, "SIGTERM": 143}


def add_subparser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    r = subparsers.add_parser("run", help="run a rig config")
    r.add_argument("config", help="rig YAML (e.g. configs/emfs_fuel.yaml)")
    r.add_argument("--role", action="append", help="run only this role (repeat for several); default: all")
    r.add_argument("--clock", choices=("virtual", "wall"), help="override the config's clock")
    r.add_argument("--wait-mode", choices=("sleep_spin", "spin", "sleep"), help="how the wall clock waits")
    r.add_argument("--duration", type=float, help="seconds to run (default: the config's duration_s)")
    r.add_argument("--bus", help="override the bus, e.g. socketcan:vcan0 or 'pcan:PCAN_USBBUS1 bitrate=500000'")
    r.add_argument("--log", help="MCAP log path (default: the config's log.path)")
    r.add_argument("--no-log", action="store_true", help="do not write an MCAP log")
    r.add_argument("--observe", action="store_true", help="every role decodes every message of its DBCs")
    rt = r.add_mutually_exclusive_group()
    rt.add_argument("--realtime", action="store_true",
                    help="SCHED_FIFO, locked memory, frozen gc for a wall-clock run: the config's realtime: "
                         "section, or its defaults (see rig rt-check); a warning where not permitted")
    rt.add_argument("--no-realtime", action="store_true", help="normal scheduling, whatever the config says")
    r.add_argument("--describe", action="store_true",
                   help="print the run plan (roles, nodes, bound ports, messages, faults) and exit")
    rp = r.add_argument_group(
        "mixed replay", "send the frames of a log from inside the run, as the outside roles (a recorded "
        "VCU against the live plant, recorded plant feedback against the live VCU); see rig replay")
    rp.add_argument("--replay", metavar="LOG", help="rig MCAP log or any python-can log (ASC, BLF, TRC, candump, CSV)")
    rp.add_argument("--replay-format", metavar="FMT", help="the log's format where its suffix does not tell")
    rp.add_argument("--replay-sender", action="append", metavar="NODE",
                    help="only the frames of DBC messages this node sends (repeatable); default: every "
                         "frame a role run here expects from outside")
    rp.add_argument("--replay-speed", type=float, default=1.0, metavar="X", help="log time scale (2 = twice as fast)")
    rp.add_argument("--replay-e2e", choices=("keep", "reprotect"), default="keep",
                    help="keep the logged E2E counters and CRCs, or protect every frame anew")
    add_live_arguments(r, "the run", "the first cycle")
    r.add_argument("-q", "--quiet", action="store_true")
    r.set_defaults(func=_run)


def _duration_ns(seconds: float | None) -> int | None:
    if seconds is None:
        return None
    if not math.isfinite(seconds) or seconds <= 0 or seconds > 1e7:
        raise ConfigError(f"--duration: expected a number of seconds greater than 0 and at most 1e7, but got {seconds}.")
    return round(seconds * 1e9)


def _replay_feed(args: argparse.Namespace, plan: RunPlan) -> ReplayFeed:
    """The feed of ``--replay LOG``: the frames the roles run here expect from outside, or those of
    ``--replay-sender`` nodes; its problems (a damaged log) printed as warnings."""
    import sys

    import numpy as np

    from rig.log.reader import cap_problems
    from rig.replay.feed import ReplayFeed, outside_index
    from rig.replay.rewrite import FrameRewriter
    from rig.replay.select import Selection, select
    from rig.replay.source import load_frames

    table = load_frames(args.replay, fmt=args.replay_format)
    for problem in cap_problems(table.problems):
        print(f"rig run: warning: {problem}", file=sys.stderr)
    databases = [d.database for d in plan.databases]
    index = outside_index(table, plan)
    if args.replay_sender:
        chosen = select(table, Selection(senders=frozenset(args.replay_sender)), databases)
        index = np.intersect1d(index, chosen)
    if len(index) == 0:
        raise ConfigError(f"--replay {args.replay}: no frame of the log is one the roles run here expect "
                          f"from outside ({', '.join(plan.role_names)})")
    rewriter = FrameRewriter(databases, e2e=args.replay_e2e) if args.replay_e2e != "keep" else None
    return ReplayFeed(table, index, speed=args.replay_speed, rewriter=rewriter)


def _live_sink(args: argparse.Namespace) -> LiveSink | None:
    """``--live [HOST:]PORT``: the live stream's sink (its server starts with the rig)."""
    address = live_address(args)
    if address is None:
        return None
    from rig.live import LiveSink

    return LiveSink(address, backlog=args.live_backlog)


def _realtime(args: argparse.Namespace, configured: RealtimeSettings) -> RealtimeSettings:
    """``--realtime``: the config's ``realtime:`` settings, or the defaults; ``--no-realtime``: off."""
    from rig.realtime import REALTIME_OFF, RealtimeSettings

    if args.no_realtime:
        return REALTIME_OFF
    if args.realtime:
        return configured if configured.enabled else RealtimeSettings()
    return configured


def _run(args: argparse.Namespace) -> int:
    import sys

    from rig.binding import plan_run
    from rig.bus import parse_bus_spec
    from rig.cli.progress import ProgressLine, RunProgress
    from rig.config import load_config
    from rig.loop import Rig

    if args.bus is not None:
        try:
            parse_bus_spec(args.bus)
        except BusError as exc:
            raise ConfigError(f"--bus: {exc}") from None
    cfg = load_config(args.config)
    plan = plan_run(cfg, roles=args.role, bus=args.bus, clock=args.clock, wait_mode=args.wait_mode,
                    duration_ns=_duration_ns(args.duration), observe=args.observe)
    if args.describe:
        print(plan.describe())
        return 0
    feeds: list[ReplayFeed] = []
    if args.replay is not None:
        from rig.replay.feed import received_by_ns

        feed = _replay_feed(args, plan)
        feeds.append(feed)
        if args.duration is None:  # the log's length, not the config's duration
            last = int(feed.offset_ns[-1])  # the feed has frames (else _replay_feed refused the log)
            plan = dataclasses.replace(plan, duration_ns=received_by_ns(last, plan.period_ns))
    log_path: Any = False if args.no_log else (args.log or True)
    # the progress line on a terminal (its own thread draws it: the loop only hands over stats windows)
    progress = RunProgress(plan.duration_ns / 1e9 if plan.duration_ns else None) \
        if not args.quiet and sys.stdout.isatty() else None
    sinks: list[Sink] = [progress] if progress is not None else []
    live = _live_sink(args)
    if live is not None:
        sinks.append(live)
    with Rig(plan, log_path=log_path, feeds=feeds, realtime=_realtime(args, cfg.realtime), sinks=sinks) as rig:
        for warning in rig.realtime.warnings:
            print(f"rig run: warning: realtime: {warning}", file=sys.stderr, flush=True)
        if live is not None:  # also with -q: where to connect (a port 0 is the system's pick)
            print(live_line(live.url, live.address), flush=True)
        if not args.quiet:
            print(f"rig: {cfg.name}: roles {', '.join(rig.role_names)} on {args.bus or cfg.bus}, "
                  f"{plan.clock.kind} clock, period {cfg.period_ns // 1000} us", flush=True)
            if rig.realtime.enabled:
                print(f"  {rig.realtime.describe()}", flush=True)
            for feed in feeds:
                print(f"  replay: {feed.describe()}", flush=True)
            for role, d in plan.summary().items():
                print(f"  role {role}: nodes {', '.join(d['nodes']) or '-'}; sends {', '.join(d['sends']) or '-'}; "
                      f"rest bus {', '.join(d['rest_bus']) or '-'}; expects {', '.join(d['expects_local'] + d['expects_outside']) or '-'}"
                      + (f" (from outside: {', '.join(d['expects_outside'])})" if d["expects_outside"] else ""), flush=True)
        if live is not None and args.live_wait is not None:
            wait_for_a_client(live.wait_for_client, args.live_wait)
        if progress is None:
            result = rig.run()
        else:
            with ProgressLine(sys.stdout, progress.render, name="rig-run-progress"):
                result = rig.run()
    if not args.quiet:
        print(result.stats.format())
        for name, model in result.nodes.items():
            outs = "  ".join(f"{k}={v:.4g}" for k, v in model.outputs.items())
            print(f"  {name}: {outs}")
        if result.log_path is not None:
            print(f"log: {result.log_path}")
        report = live.report() if live is not None else None
        if report is not None:
            print(report.line())
    code = EXIT_SIGNAL.get(result.stats.stopped_by)
    if code is not None:
        print(f"rig: interrupted ({result.stats.stopped_by}); the log is complete", flush=True)
        return code
    if any(f.table.problems for f in feeds):
        return 1  # the run went fine, but the replayed log was damaged (its warnings above), as rig replay says
    return 0
