"""``rig dbc check FILE ...``: is a DBC fit for rig use?"""

from __future__ import annotations

import argparse


def add_subparser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    d = subparsers.add_parser("dbc", help="DBC tools").add_subparsers(dest="dbc_command", required=True)
    dc = d.add_parser("check", help="validate DBC files for rig use")
    dc.add_argument("files", nargs="+")
    dc.set_defaults(func=_check)


def _check(args: argparse.Namespace) -> int:
    from rig.dbc import main_check

    return main_check(args.files)
