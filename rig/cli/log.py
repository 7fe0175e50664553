"""``rig log info FILE`` and ``rig log export FILE``: read a run's MCAP log.

Exit codes: 0 = done, 1 = done but the log is damaged or was not closed (each problem
one line on stderr, prefixed ``rig log info: warning:`` / ``rig log export: warning:``; at
most ``rig.log.reader.MAX_PROBLEMS`` of them, then one line counting the rest), 2 = error
(one line ``rig: error: ...`` as for every command: not an MCAP file, unreadable, bad
option). ``rig log info`` reads every chunk and checks its CRC: a damaged record in a
closed log exits 1 too.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TextIO


def add_subparser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    lg = subparsers.add_parser("log", help="MCAP log tools").add_subparsers(dest="log_command", required=True)
    li = lg.add_parser("info", help="channels, counts, time range, attachments")
    li.add_argument("file")
    li.set_defaults(func=_info)
    le = lg.add_parser("export", help="export decoded signals (CSV) or frames (candump, ASC)")
    le.add_argument("file")
    le.add_argument("--format", choices=("csv", "candump", "asc"), default="csv")
    le.add_argument("-o", "--output", help="output file (default: beside the log); - = stdout; a directory = one wide CSV per message")
    le.add_argument(
        "--message",
        action="append",
        help="only this DBC message (repeatable): its signals (csv) or the frames logged with that message name (candump, asc)",
    )
    le.add_argument(
        "--channel",
        action="append",
        metavar="ROLE=NAME",
        help="map a role to a candump interface (plant=vcan0) or an ASC channel number "
        "(plant=1), repeatable; every role of the exported frames needs one. Default: candump "
        "uses the role as interface, ASC numbers the roles 1, 2, ... in sorted order",
    )
    le.add_argument("-q", "--quiet", action="store_true",
                    help="no progress line and no report line (warnings still on stderr)")
    le.set_defaults(func=_export)


def _info(args: argparse.Namespace) -> int:
    return run_info(args.file)


def _export(args: argparse.Namespace) -> int:
    return run_export(args.file, args.format, args.output, args.message or None, args.channel,
                      quiet=args.quiet)


def run_info(path: str) -> int:
    """``rig log info FILE``: the log's summary on stdout; 0 fine, 1 damaged but read, 2 error."""
    from rig.log.reader import cap_problems, format_info, read_info

    info = read_info(path)  # a LogError goes to rig.cli.main: "rig: error: ...", exit 2
    print(format_info(info))
    for problem in cap_problems(info.problems):
        print(f"rig log info: warning: {problem}", file=sys.stderr)
    return 1 if info.problems else 0


def parse_channels(items: list[str] | None) -> dict[str, str] | None:
    """``--channel ROLE=NAME`` arguments as a role -> name map (None without any); LogError
    (one line) for an item without ``=``, an empty role or name, or a role given twice."""
    from rig.errors import LogError

    if not items:
        return None
    out: dict[str, str] = {}
    for item in items:
        role, sep, name = item.partition("=")
        role, name = role.strip(), name.strip()
        if not sep or not role or not name:
            raise LogError(
                f"--channel {item!r}: expected ROLE=INTERFACE (candump, e.g. plant=vcan0) or "
                "ROLE=NUMBER (asc, e.g. plant=1)"
            )
        if role in out:
            raise LogError(f"--channel: role {role!r} is mapped twice ({out[role]!r}, {name!r})")
        out[role] = name
    return out


def _export_with_progress(
    path: str, dest: str | TextIO, fmt: str, messages: list[str] | None, problems: list[str],
    mapping: dict[str, str] | None, used: dict[str, str],
) -> int:
    """:func:`rig.log.export.export_log` with a progress line on stdout (a terminal), drawn by
    its own thread from the exporter's :class:`~rig.log.export.ExportPosition`. The log's span and
    counts come from its summary (:func:`rig.log.reader.read_span`); a log that was not closed has
    its span from its chunks' headers and no count (reading it twice would cost more than the line
    is worth)."""
    from rig.cli.progress import ExportProgress, ProgressLine
    from rig.log.export import ExportPosition, export_log
    from rig.log.reader import read_span
    from rig.log.schemas import TOPIC_RX, TOPIC_SIGNALS_PREFIX, TOPIC_TX

    span = read_span(path)  # LogError: "rig: error:", exit 2 (as the export's own)
    counts = span.counts
    total: int | None = None
    if fmt == "csv":
        what = "messages"
        if counts is not None:
            topics = [t for t in counts if t.startswith(TOPIC_SIGNALS_PREFIX)] if messages is None \
                else [TOPIC_SIGNALS_PREFIX + m for m in messages]
            total = sum(counts.get(t, 0) for t in topics)
    else:
        what = "frames"  # with --message the frames of those messages are not counted apart
        if counts is not None and messages is None:
            total = counts.get(TOPIC_RX, 0) + counts.get(TOPIC_TX, 0)
    position = ExportPosition()
    progress = ExportProgress(position, what, total=total, start_ns=span.start_ns, end_ns=span.end_ns)
    with ProgressLine(sys.stdout, progress.render, name="rig-export-progress"):
        return export_log(path, dest, fmt, messages=messages, problems=problems, channels=mapping,
                          channels_used=used, position=position)


def run_export(
    path: str, fmt: str, out: str | None, messages: list[str] | None,
    channels: list[str] | None = None, *, quiet: bool = False,
) -> int:
    """``rig log export FILE --format csv|candump|asc [-o OUT] [--message NAME ...]
    [--channel ROLE=NAME ...] [-q]``.

    ``OUT`` defaults to FILE with the format's suffix (.csv/.log/.asc); ``-`` is stdout
    (the report lines then go to stderr); an existing directory gives wide per-message
    CSVs. ``--channel`` maps roles to candump interfaces or ASC channel numbers; an ASC
    export prints the mapping it used (``channel 1 = ecu, channel 2 = plant``). On a terminal
    (stdout, not the export itself) a progress line shows the records read and the log time
    of the log's span (:class:`rig.cli.progress.ExportProgress`), cleared before the report;
    ``quiet``: neither line nor report. 0 = done, 1 = written but the log was damaged, 2 = error.
    """
    from rig.log.export import asc_channel_text, default_output, export_log
    from rig.log.reader import cap_problems

    problems: list[str] = []
    mapping = parse_channels(channels)
    if mapping is not None and fmt == "csv":
        from rig.errors import LogError

        raise LogError("--channel maps roles to candump interfaces or ASC channels; csv has none")
    target = out if out is not None else str(default_output(path, fmt))
    dest: str | TextIO = sys.stdout if target == "-" else target
    used: dict[str, str] = {}
    if quiet or target == "-" or not sys.stdout.isatty():
        n = export_log(path, dest, fmt, messages=messages, problems=problems, channels=mapping,
                       channels_used=used)  # LogError: "rig: error:", exit 2
    else:
        n = _export_with_progress(path, dest, fmt, messages, problems, mapping, used)
    if quiet:
        for problem in cap_problems(problems):
            print(f"rig log export: warning: {problem}", file=sys.stderr)
        return 1 if problems else 0
    if fmt == "csv":
        what = "message rows" if target != "-" and Path(target).is_dir() else "signal rows"
    else:
        what = "frames"
    where = "stdout" if target == "-" else target
    report = sys.stderr if target == "-" else sys.stdout
    print(f"wrote {n} {what} ({fmt}) to {where}", file=report)
    if fmt == "asc" and used:
        print(asc_channel_text(used), file=report)
    for problem in cap_problems(problems):
        print(f"rig log export: warning: {problem}", file=sys.stderr)
    return 1 if problems else 0
