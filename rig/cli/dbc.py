"""``rig dbc check FILE ...``: is a DBC fit for rig use?

The checks are the library's (:func:`rig.dbc.check_dbc`); this command prints
each problem on one line (``FILE: message "M" signal "S": ...``; a file that
cannot be read or loaded is one such line), then a summary.

Exit codes: 0 when there are no errors (warnings alone are fine), 1 when any
file has an error or cannot be loaded; 2 for a usage error (argparse). The code
is decided before anything is printed, so it does not depend on the output: a
reader that stops early (``rig dbc check x.dbc | head -1``) gets the same code.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass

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


@dataclass(frozen=True)
class CheckReport:
    """What ``rig dbc check`` prints (one line per problem, then a summary) and its exit code."""

    lines: tuple[str, ...]
    errors: int
    warnings: int

    @property
    def exit_code(self) -> int:
        return 1 if self.errors else 0


def check_report(paths: Sequence[str]) -> CheckReport:
    """Check every DBC of ``paths``; a file that cannot be loaded counts as one error."""
    from rig.dbc import check_dbc  # cantools: imported when the command runs, not for --help

    if not paths:
        return CheckReport(("rig dbc check: no DBC files given",), 1, 0)
    lines: list[str] = []
    errors = warnings = 0
    for path in paths:
        try:
            problems = check_dbc(path)
        except DbcError as exc:
            lines.append(str(exc))
            errors += 1
            continue
        for problem in problems:
            lines.append(str(problem))
            if problem.is_error:
                errors += 1
            else:
                warnings += 1
    lines.append(
        f"{_plural(len(paths), 'DBC file')} checked: {_plural(errors, 'error')}, "
        f"{_plural(warnings, 'warning')}"
    )
    return CheckReport(tuple(lines), errors, warnings)


def _discard_stdout() -> None:
    """Point stdout at the null device so that the interpreter's final flush cannot fail again."""
    try:
        target = sys.stdout.fileno()
    except (OSError, ValueError):  # not a file (a test's capture): nothing is flushed at exit
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, target)
    finally:
        os.close(devnull)


def check(paths: Sequence[str]) -> int:
    """``rig dbc check FILE...``: print problems one per line and a summary.

    Returns 0 when there are no errors, 1 otherwise (also for no files); a reader
    that closes the pipe early does not change the code.
    """
    report = check_report(paths)
    try:
        for line in report.lines:
            print(line)
        sys.stdout.flush()
    except BrokenPipeError:
        _discard_stdout()
    return report.exit_code
