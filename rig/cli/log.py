"""``rig log info FILE`` and ``rig log export FILE``: read a run's MCAP log."""

from __future__ import annotations

import argparse


def add_subparser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    lg = subparsers.add_parser("log", help="MCAP log tools").add_subparsers(dest="log_command", required=True)
    li = lg.add_parser("info", help="channels, counts, time range, attachments")
    li.add_argument("file")
    li.set_defaults(func=_info)
    le = lg.add_parser("export", help="export decoded signals (CSV) or frames (candump, ASC)")
    le.add_argument("file")
    le.add_argument("--format", choices=("csv", "candump", "asc"), default="csv")
    le.add_argument("-o", "--output", help="output file (default: beside the log)")
    le.add_argument("--message", action="append", help="only these messages (CSV)")
    le.set_defaults(func=_export)


def _info(args: argparse.Namespace) -> int:
    from rig.log.reader import main_info

    return main_info(args.file)


def _export(args: argparse.Namespace) -> int:
    from rig.log.export import main_export

    return main_export(args.file, args.format, args.output, args.message or None)
