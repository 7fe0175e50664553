"""The ``rig`` command.

    rig run CONFIG [--role R ...] [--clock virtual|wall] [--duration S] [--bus SPEC] [--log PATH|--no-log]
    rig dbc check FILE ...
    rig log info FILE
    rig log export FILE --format csv|candump|asc [-o OUT] [--message NAME ...]
    rig plot FILE [-o OUT.png] [--layout NAME] [--signal M.S ...] [--node n.port ...] [--from S] [--to S]

Every error the rig raises on purpose is printed as one line ``rig: error: ...`` with exit code 2;
a run that fails (a node raised, a thread died) exits 1 after its log has been closed.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from rig.errors import RigError, RunError


def _cmd_run(args: argparse.Namespace) -> int:
    from rig.clock import make_clock
    from rig.config import load_config
    from rig.loop import Rig

    cfg = load_config(args.config)
    clock_kind = args.clock or cfg.clock
    clock = make_clock(clock_kind, mode=args.wait_mode or cfg.wait_mode, spin_margin_ns=cfg.spin_margin_ns)
    duration_ns = int(args.duration * 1e9) if args.duration is not None else None
    log_path: Any = False if args.no_log else (args.log or True)
    with Rig(cfg, roles=args.role or None, clock=clock, bus=args.bus, log_path=log_path) as rig:
        if not args.quiet:
            print(f"rig: {cfg.name}: roles {', '.join(rig.role_names)} on {args.bus or cfg.bus}, "
                  f"{clock_kind} clock, period {cfg.period_ns // 1000} us", flush=True)
            for role, d in rig.describe().items():
                print(f"  role {role}: nodes {', '.join(d['nodes']) or '-'}; sends {', '.join(d['sends']) or '-'}; "
                      f"rest bus {', '.join(d['rest_bus']) or '-'}; expects {', '.join(d['expects_local'] + d['expects_outside']) or '-'}"
                      + (f" (from outside: {', '.join(d['expects_outside'])})" if d["expects_outside"] else ""), flush=True)
        result = rig.run(duration_ns)
    if not args.quiet:
        print(result.stats.format())
        for name, model in result.nodes.items():
            outs = "  ".join(f"{k}={v:.4g}" for k, v in model.outputs.items())
            print(f"  {name}: {outs}")
        if result.log_path is not None:
            print(f"log: {result.log_path}")
    return 0


def _cmd_dbc_check(args: argparse.Namespace) -> int:
    from rig.dbc import main_check

    return main_check(args.files)


def _cmd_log_info(args: argparse.Namespace) -> int:
    from rig.log.reader import main_info

    return main_info(args.file)


def _cmd_log_export(args: argparse.Namespace) -> int:
    from rig.log.export import main_export

    return main_export(args.file, args.format, args.output, args.message or None)


def _cmd_plot(args: argparse.Namespace) -> int:
    from rig.plot import main_plot

    return main_plot(args.file, args.output, args.layout, args.signal, args.node, args.t_from, args.t_to)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rig", description="HIL rig controller: CAN (DBC), real-time loop, MCAP logs.")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a rig config")
    r.add_argument("config", help="rig YAML (e.g. configs/emfs_fuel.yaml)")
    r.add_argument("--role", action="append", help="run only this role (repeat for several); default: all")
    r.add_argument("--clock", choices=("virtual", "wall"), help="override the config's clock")
    r.add_argument("--wait-mode", choices=("sleep_spin", "spin", "sleep"), help="how the wall clock waits")
    r.add_argument("--duration", type=float, help="seconds to run (default: the config's duration_s)")
    r.add_argument("--bus", help="override the bus, e.g. socketcan:vcan0 or 'pcan:PCAN_USBBUS1 bitrate=500000'")
    r.add_argument("--log", help="MCAP log path (default: the config's log.path)")
    r.add_argument("--no-log", action="store_true", help="do not write an MCAP log")
    r.add_argument("-q", "--quiet", action="store_true")
    r.set_defaults(func=_cmd_run)

    d = sub.add_parser("dbc", help="DBC tools").add_subparsers(dest="dbc_command", required=True)
    dc = d.add_parser("check", help="validate DBC files for rig use")
    dc.add_argument("files", nargs="+")
    dc.set_defaults(func=_cmd_dbc_check)

    lg = sub.add_parser("log", help="MCAP log tools").add_subparsers(dest="log_command", required=True)
    li = lg.add_parser("info", help="channels, counts, time range, attachments")
    li.add_argument("file")
    li.set_defaults(func=_cmd_log_info)
    le = lg.add_parser("export", help="export decoded signals (CSV) or frames (candump, ASC)")
    le.add_argument("file")
    le.add_argument("--format", choices=("csv", "candump", "asc"), default="csv")
    le.add_argument("-o", "--output", help="output file (default: beside the log)")
    le.add_argument("--message", action="append", help="only these messages (CSV)")
    le.set_defaults(func=_cmd_log_export)

    pl = sub.add_parser("plot", help="plot a run from its MCAP log (PNG)")
    pl.add_argument("file")
    pl.add_argument("-o", "--output", help="PNG path (default: beside the log)")
    pl.add_argument("--layout", help="fhev_engine_start | emfs_fuel (default: from the run's name)")
    pl.add_argument("--signal", action="append", help="Message.Signal to plot (repeat)")
    pl.add_argument("--node", action="append", help="node.port to plot (repeat)")
    pl.add_argument("--from", dest="t_from", type=float, help="start, s from the log start")
    pl.add_argument("--to", dest="t_to", type=float, help="end, s from the log start")
    pl.set_defaults(func=_cmd_plot)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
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
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
