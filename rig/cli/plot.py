"""``rig plot FILE``: draw a run from its MCAP log (PNG).

    rig plot LOG [-o OUT.png] [--layout FILE.plot.yaml|NAME] [--signal M.S ...] [--node n.port ...]
             [--from S] [--to S]

OUT defaults to LOG with the suffix ``.png``. Without ``--layout`` or series, the layout beside
the run's config (rig/plot.py). Exit code 0 = written, 1 = written but the log is damaged (a
warning line per problem on stderr), 2 = error (one line on stderr).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rig.errors import LogError
from rig.log.schemas import TOPIC_NODES_PREFIX


def add_subparser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    pl = subparsers.add_parser("plot", help="plot a run from its MCAP log (PNG)")
    pl.add_argument("file")
    pl.add_argument("-o", "--output", help="PNG path (default: beside the log)")
    pl.add_argument(
        "--layout",
        help="layout file (*.plot.yaml) or a shipped layout's name (fhev_engine_start, emfs_fuel); "
        "default: <config stem>.plot.yaml beside the run's config, or the layout there listing it",
    )
    pl.add_argument("--signal", action="append", help="Message.Signal to plot (repeat)")
    pl.add_argument("--node", action="append", help="node.port to plot (repeat)")
    pl.add_argument("--from", dest="t_from", type=float, help="start, s from the log start")
    pl.add_argument("--to", dest="t_to", type=float, help="end, s from the log start")
    pl.set_defaults(func=_plot)


def _plot(args: argparse.Namespace) -> int:
    from rig.plot import build_plot

    path = str(args.file)
    items = list(args.signal or [])
    items += [n if n.startswith(("node:", TOPIC_NODES_PREFIX)) else f"node:{n}" for n in args.node or []]
    target = Path(args.output) if args.output is not None else Path(path).with_suffix(".png")
    if target.exists() and Path(path).exists() and target.samefile(path):
        raise LogError(f"{path}: output would overwrite the log")
    with build_plot(
        path, layout=args.layout, series=items or None, t_from=args.t_from, t_to=args.t_to
    ) as plot:
        written = plot.save(target)
    n_lines = sum(len(p.lines) for p in plot.panels)
    w, h = plot.size_px
    what = f"layout {plot.layout}" if plot.layout else "series list"
    print(f"wrote {written} ({what}: {len(plot.panels)} panels, {n_lines} series, {w}x{h} px)")
    for m in plot.missing:
        print(f"rig plot: note: not in log: {m}", file=sys.stderr)
    for problem in plot.problems:
        print(f"rig plot: warning: {problem}", file=sys.stderr)
    return 1 if plot.problems else 0
