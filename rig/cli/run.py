"""``rig run CONFIG``: build a rig from its config and run it."""

from __future__ import annotations

import argparse
from typing import Any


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
    r.add_argument("-q", "--quiet", action="store_true")
    r.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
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
