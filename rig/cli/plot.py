"""``rig plot FILE``: draw a run from its MCAP log (PNG)."""

from __future__ import annotations

import argparse


def add_subparser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    pl = subparsers.add_parser("plot", help="plot a run from its MCAP log (PNG)")
    pl.add_argument("file")
    pl.add_argument("-o", "--output", help="PNG path (default: beside the log)")
    pl.add_argument("--layout", help="fhev_engine_start | emfs_fuel (default: from the run's name)")
    pl.add_argument("--signal", action="append", help="Message.Signal to plot (repeat)")
    pl.add_argument("--node", action="append", help="node.port to plot (repeat)")
    pl.add_argument("--from", dest="t_from", type=float, help="start, s from the log start")
    pl.add_argument("--to", dest="t_to", type=float, help="end, s from the log start")
    pl.set_defaults(func=_plot)


def _plot(args: argparse.Namespace) -> int:
    from rig.plot import main_plot

    return main_plot(args.file, args.output, args.layout, args.signal, args.node, args.t_from, args.t_to)
