"""``rig dbc check FILE ...``: is a DBC fit for rig use?

The checks are the library's (:func:`rig.dbc.check_dbc`); this command prints
each problem on one line, then a summary, and exits 0 when there are no errors
(warnings alone are fine), 1 otherwise.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from rig.errors import DbcError


def add_subparser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    d = subparsers.add_parser("dbc", help="DBC tools").add_subparsers(dest="dbc_command", required=True)
    dc = d.add_parser("check", help="validate DBC files for rig use")
    dc.add_argument("files", nargs="+")
    dc.set_defaults(func=_check)


def _check(args: argparse.Namespace) -> int:
    return check(args.files)


def _plural(count: int, word: str) -> str:
    return f"{count} {word}" if count == 1 else f"{count} {word}s"


def check(paths: Sequence[str]) -> int:
    """``rig dbc check FILE...``: print problems one per line and a summary.

    A file that cannot be loaded counts as one error (its one-line DbcError is
    printed). Returns 0 when there are no errors, 1 otherwise (also for no files).
    """
    from rig.dbc import check_dbc  # cantools: imported when the command runs, not for --help

    if not paths:
        print("rig dbc check: no DBC files given")
        return 1
    errors = warnings = 0
    for path in paths:
        try:
            problems = check_dbc(path)
        except DbcError as exc:
            print(exc)
            errors += 1
            continue
        for problem in problems:
            print(problem)
            if problem.is_error:
                errors += 1
            else:
                warnings += 1
    print(
        f"{_plural(len(paths), 'DBC file')} checked: {_plural(errors, 'error')}, "
        f"{_plural(warnings, 'warning')}"
    )
    return 1 if errors else 0
