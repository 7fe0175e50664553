"""``rig test SEQ_OR_DIR...``: run test sequences, one line per case, a verdict table, JUnit/HTML.

Every ``*.seq.yaml`` named (or found below a named directory) is loaded first, so a malformed one
stops the command before anything runs; then each case (a sequence at one point of its parameter
grid) runs in its own rig, one after another. ``-k`` keeps the cases whose id matches a pytest-like
expression (case-insensitive substrings joined by ``and``/``or``/``not`` and parentheses),
``--tag`` those with one of the given tags. The exit code is that of the worst outcome:

    0    every case passed (or was skipped)
    1    a case failed (FAIL) or proved nothing (INCONCLUSIVE)
    2    a malformed sequence or a bad argument (nothing run, or that case could not be bound)
    3    an ERROR in the test system (the rig, a bus, a node broke)
    130  aborted (Ctrl-C): the case that ran is ABORTED, the rest did not run

JUnit XML (``--junit``) and the HTML report (``--report``, with the plotted signals) are written
for every case that ran, also after a failure or Ctrl-C; ``--log-dir`` keeps one MCAP log per case,
named after its case id.
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import os
import re
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final, TextIO

from rig.cli.live_options import (
    LATE_WAIT_S,
    add_live_arguments,
    live_address,
    live_line,
    wait_for_a_client,
)
from rig.cli.progress import ProgressLine
from rig.errors import BusError, ConfigError, RigError
from rig.sequence.records import CaseRecord
from rig.sequence.report import ReportError, SeriesData
from rig.sequence.verdict import Verdict, combine
from rig.sinks import RunInfo, Sink

if TYPE_CHECKING:
    from rig.live import LiveServer
    from rig.sequence.file import CasePlan

EXIT_PASSED: Final = 0
EXIT_FAILED: Final = 1
EXIT_MALFORMED: Final = 2
EXIT_ERROR: Final = 3
EXIT_ABORTED: Final = 130

EXIT_OF_VERDICT: Final[Mapping[Verdict, int]] = {
    Verdict.PASS: EXIT_PASSED,
    Verdict.SKIPPED: EXIT_PASSED,
    Verdict.FAIL: EXIT_FAILED,
    Verdict.INCONCLUSIVE: EXIT_FAILED,
    Verdict.ERROR: EXIT_ERROR,
    Verdict.ABORTED: EXIT_ABORTED,
}
"""The exit code of a run whose combined verdict (:func:`rig.sequence.verdict.combine`) is this."""

JUNIT_SUITE: Final = "rig test"
"""The JUnit suite (and ``classname``) of every case: the same whatever files a run takes."""

_COLOURS: Final[Mapping[Verdict, str]] = {
    Verdict.PASS: "\033[1;32m",
    Verdict.FAIL: "\033[1;31m",
    Verdict.ERROR: "\033[1;33m",
    Verdict.ABORTED: "\033[1;35m",
    Verdict.INCONCLUSIVE: "\033[33m",
    Verdict.SKIPPED: "\033[2m",
}
_RESET: Final = "\033[0m"
_BAD: Final = frozenset({Verdict.FAIL, Verdict.ERROR, Verdict.ABORTED, Verdict.INCONCLUSIVE})
_UNSAFE: Final = re.compile(r"[^A-Za-z0-9._,=+-]+")
#: seconds between two redraws of the progress line
PROGRESS_PERIOD_S: Final = 0.2
#: wall-clock seconds a virtual-time case runs before its progress line shows
VIRTUAL_AFTER_S: Final = 0.5


def add_subparser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    t = subparsers.add_parser("test", help="run test sequences (*.seq.yaml): verdicts, JUnit, HTML report")
    t.add_argument("paths", nargs="+", metavar="SEQ_OR_DIR", help="sequence files, or directories to search for *.seq.yaml")
    t.add_argument("--role", action="append", help="run only this role (repeat for several); default: the sequence's roles")
    t.add_argument("--bus", help="override the bus, e.g. socketcan:vcan0 or udp_multicast:239.0.0.1")
    t.add_argument("--clock", choices=("virtual", "wall"), help="override the config's clock")
    t.add_argument("--junit", metavar="X.xml", help="write JUnit XML (Jenkins, GitLab)")
    t.add_argument("--report", metavar="R.html", help="write a self-contained HTML report with plots")
    t.add_argument("--log-dir", metavar="DIR", help="write one MCAP log per case into DIR, named after the case id")
    t.add_argument("-k", dest="keyword", metavar="EXPR",
                   help='run the cases whose id matches: substrings with "and", "or", "not", parentheses')
    t.add_argument("--tag", action="append", help="run only the cases with this tag (repeat: any of them)")
    t.add_argument("-q", "--quiet", action="store_true", help="no line per case and no progress: the table only")
    add_live_arguments(t, "each case", f"the first case (and up to {LATE_WAIT_S:g} s before a later case whose rig "
                                       "adds channels, for a watching client to subscribe them)")
    t.set_defaults(func=_test)


# ---------------------------------------------------------------------- -k EXPR
class KeywordExpr:
    """A pytest-like ``-k`` expression over case ids: words match as case-insensitive substrings;
    ``not`` > ``and`` > ``or`` in precedence; parentheses group. A bad one is a :class:`ConfigError`."""

    _TOKEN: Final = re.compile(r"\(|\)|[^\s()]+")

    def __init__(self, text: str) -> None:
        self.text = text
        self._tokens = self._TOKEN.findall(text)
        self._i = 0
        if not self._tokens:
            raise self._error("Expected a word, but the expression is empty.")
        self._match = self._or()
        if self._i < len(self._tokens):
            raise self._error(f'Expected "and", "or" or the end, but got "{self._tokens[self._i]}".')

    def matches(self, case_id: str) -> bool:
        """True when ``case_id`` is selected by the expression."""
        return self._match(case_id.lower())

    def _error(self, text: str) -> ConfigError:
        return ConfigError(f'-k "{self.text}": {text}')

    def _peek(self) -> str | None:
        return self._tokens[self._i] if self._i < len(self._tokens) else None

    def _or(self) -> Callable[[str], bool]:
        parts = [self._and()]
        while self._peek() == "or":
            self._i += 1
            parts.append(self._and())
        return parts[0] if len(parts) == 1 else (lambda s: any(p(s) for p in parts))

    def _and(self) -> Callable[[str], bool]:
        parts = [self._not()]
        while self._peek() == "and":
            self._i += 1
            parts.append(self._not())
        return parts[0] if len(parts) == 1 else (lambda s: all(p(s) for p in parts))

    def _not(self) -> Callable[[str], bool]:
        token = self._peek()
        if token is None:
            raise self._error("Expected a word or \"(\" at the end, but got nothing.")
        self._i += 1
        if token == "not":
            inner = self._not()
            return lambda s: not inner(s)
        if token == "(":
            inner = self._or()
            if self._peek() != ")":
                raise self._error('Expected ")", but got ' + (f'"{self._peek()}".' if self._peek() else "the end."))
            self._i += 1
            return inner
        if token in (")", "and", "or"):
            raise self._error(f'Expected a word or "(", but got "{token}".')
        word = token.lower()
        return lambda s: word in s


def select(plans: Sequence[CasePlan], *, keyword: str | None, tags: Sequence[str] | None) -> list[CasePlan]:
    """The cases of ``plans`` that ``-k keyword`` and ``--tag`` keep, in order."""
    expr = KeywordExpr(keyword) if keyword is not None else None
    wanted = set(tags or ())
    return [p for p in plans
            if (expr is None or expr.matches(p.id)) and (not wanted or wanted.intersection(p.tags))]


# ---------------------------------------------------------------------- outcomes
@dataclass(frozen=True)
class CaseOutcome:
    """A case as ``rig test`` ran it: its record, log, plotted signals; ``malformed`` when the
    sequence could not be bound to its rig (an unknown signal, a broken rig config)."""

    record: CaseRecord
    log_path: Path | None = None
    series: Mapping[str, SeriesData] = field(default_factory=dict)
    malformed: bool = False


def exit_code(outcomes: Sequence[CaseOutcome]) -> int:
    """The exit code of a run (see the module docstring): aborted 130 wins, then a malformed
    sequence 2, then by the combined verdict (ERROR 3, FAIL/INCONCLUSIVE 1, PASS/SKIPPED 0)."""
    verdict = combine(o.record.verdict for o in outcomes)
    if verdict is Verdict.ABORTED:
        return EXIT_ABORTED
    if any(o.malformed for o in outcomes):
        return EXIT_MALFORMED
    return EXIT_OF_VERDICT[verdict]


def _stub(plan: CasePlan, verdict: Verdict, error: str) -> CaseRecord:
    """The record of a case that did not get as far as its own record."""
    return CaseRecord(plan.id, plan.name, {str(k): str(v) for k, v in plan.params.items()}, tuple(plan.tags),
                      verdict, 0, 0, error=" ".join(error.split()))


def _value(value: float, unit: str) -> str:
    text = f"{value:.6g}" if math.isfinite(value) else str(value).lower()
    return f"{text} {unit}" if unit else text


def problems(record: CaseRecord) -> list[str]:
    """What went wrong in ``record``, one line each: its error, the measurements that did not pass
    (value and limits), the steps that did not pass and have no such measurement."""
    lines = [record.error] if record.error else []
    bad_steps: set[int] = set()
    for m in record.measurements:
        if m.verdict in _BAD:
            bad_steps.add(m.step)
            limits = f", limits {m.limits}" if m.limits else ""
            note = f" ({m.message})" if m.message else ""
            lines.append(f"{m.name} = {_value(m.value, m.unit)}{limits}: {m.verdict.value}{note}")
    for s in record.steps:
        if s.verdict in _BAD and s.index not in bad_steps and not (s.message and s.message == record.error):
            note = f": {s.message}" if s.message else ""
            lines.append(f'step {s.index} {s.kind} "{s.name}" {s.verdict.value}{note}')
    return lines


# ---------------------------------------------------------------------- terminal
def _paint(verdict: Verdict, text: str, colour: bool) -> str:
    return f"{_COLOURS[verdict]}{text}{_RESET}" if colour else text


def _use_colour(stream: TextIO) -> bool:
    return stream.isatty() and "NO_COLOR" not in os.environ and os.environ.get("TERM") != "dumb"


def case_lines(outcome: CaseOutcome, *, colour: bool) -> list[str]:
    """The lines printed when a case has finished: verdict, id, duration, log; then its problems."""
    r = outcome.record
    head = f"{_paint(r.verdict, f'{r.verdict.name:<12}', colour)} {r.id}  ({r.duration_s:.3f} s)"
    if outcome.log_path is not None:
        head += f"  log: {outcome.log_path}"
    return [head] + [f"{'':13}{line}" for line in problems(r)]


def verdict_table(outcomes: Sequence[CaseOutcome], *, colour: bool) -> list[str]:
    """The table after the run: case, verdict, duration, what went wrong; then a summary line."""
    rows = [(o.record.id, o.record.verdict, f"{o.record.duration_s:.3f} s", problems(o.record) or ["-"])
            for o in outcomes]
    w_id = max([len("case"), *(len(r[0]) for r in rows)])
    w_dur = max([len("duration"), *(len(r[2]) for r in rows)])
    lines = [f"{'case':<{w_id}}  {'verdict':<12}  {'duration':>{w_dur}}  failed / why"]
    for case_id, verdict, duration, why in rows:
        lines.append(f"{case_id:<{w_id}}  {_paint(verdict, f'{verdict.value:<12}', colour)}  {duration:>{w_dur}}  {why[0]}")
        lines += [f"{'':<{w_id}}  {'':<12}  {'':>{w_dur}}  {more}" for more in why[1:]]
    overall = combine(o.record.verdict for o in outcomes)
    counts = ", ".join(f"{n} {v.value}" for v in Verdict if (n := sum(o.record.verdict is v for o in outcomes)))
    lines.append(f"{len(outcomes)} case{'' if len(outcomes) == 1 else 's'}: {counts}: "
                 f"{_paint(overall, overall.name, colour)}")
    return lines


class _Progress:
    """The progress line on a terminal (stderr) while a case runs, drawn by a
    :class:`rig.cli.progress.ProgressLine`; each case feeds it through its own :class:`_ProgressSink`.
    In wall time: the case's elapsed time and its steps done. In virtual time also the schedule time
    reached (from the loop's stats windows), and only once the case has run :data:`VIRTUAL_AFTER_S`
    [s] of wall time: the short virtual cases, most of them, come and go without a flicker."""

    def __init__(self, stream: TextIO, total: int) -> None:
        self.total = total
        self.index = 0
        self.case_id = ""
        self.clock = ""  # "" until the case's run started
        self.period_ns = 0
        self.cycles = 0
        self.steps = 0
        self.t0 = time.monotonic()
        self.line = ProgressLine(stream, self._render, period_s=PROGRESS_PERIOD_S, name="rig-test-progress")

    def begin(self, index: int, case_id: str) -> _ProgressSink:
        with self.line.lock:
            self.index, self.case_id, self.clock, self.cycles, self.steps = index, case_id, "", 0, 0
            self.t0 = time.monotonic()
        return _ProgressSink(self)

    def clear(self) -> None:
        """Remove the line (before a case's own lines are printed)."""
        with self.line.lock:
            self.clock = ""
        self.line.clear()

    def _render(self) -> str | None:
        elapsed_s = time.monotonic() - self.t0
        if not self.clock or (self.clock == "virtual" and elapsed_s < VIRTUAL_AFTER_S):
            return None
        sim = f"sim {self.cycles * self.period_ns / 1e9:.1f} s in " if self.clock == "virtual" else ""
        return (f"rig test: [{self.index}/{self.total}] {self.case_id}  {sim}{elapsed_s:.1f} s, "
                f"{self.steps} step{'' if self.steps == 1 else 's'} done")

    def close(self) -> None:
        self.line.close()

    def __enter__(self) -> _Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _ProgressSink(Sink):
    """Tells :class:`_Progress` the clock and period of the case's run, the cycles done (each stats
    window) and how many steps are done."""

    def __init__(self, progress: _Progress) -> None:
        self.progress = progress

    def start(self, info: RunInfo) -> None:
        self.progress.period_ns = info.period_ns
        self.progress.clock = info.clock

    def stats(self, log_ns: int, stats: Mapping[str, Any]) -> None:
        self.progress.cycles = int(stats["cycles"])

    def test_record(self, log_ns: int, kind: str, record: Mapping[str, Any]) -> None:
        if kind == "step":
            self.progress.steps += 1


# ---------------------------------------------------------------------- files
def log_names(case_ids: Sequence[str]) -> list[str]:
    """One MCAP file name per case id: the id with every run of characters other than letters,
    digits and ``._,=+-`` made one ``_``; a name taken twice gets ``-2``, ``-3``..."""
    taken: set[str] = set()
    names = []
    for case_id in case_ids:
        stem = _UNSAFE.sub("_", case_id).strip("_.") or "case"
        name, n = f"{stem}.mcap", 1
        while name.lower() in taken:
            n += 1
            name = f"{stem}-{n}.mcap"
        taken.add(name.lower())
        names.append(name)
    return names


def _writable(option: str, path: str) -> Path:
    out = Path(path)
    if out.is_dir():
        raise ConfigError(f'{option}: "{out}" is a directory; expected a file name.')
    if not out.parent.is_dir():
        raise ConfigError(f'{option}: the directory "{out.parent}" of "{out}" does not exist.')
    return out


def _log_dir(path: str) -> Path:
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f'--log-dir: cannot create directory "{out}": {exc.strerror or exc}.') from None
    return out


# ---------------------------------------------------------------------- the command
def _plans(paths: Sequence[str]) -> list[CasePlan]:
    from rig.sequence.file import expand, find_sequences, load_sequence

    files = find_sequences(paths)
    if not files:
        raise ConfigError(f"no *.seq.yaml found in {', '.join(paths)}.")
    plans = [plan for f in files for plan in expand(load_sequence(f))]
    first: dict[str, Path] = {}
    for plan in plans:
        seen = first.setdefault(plan.id, plan.sequence.path)
        if seen != plan.sequence.path:
            raise ConfigError(f'case id "{plan.id}" is given by both {seen} and {plan.sequence.path}; '
                              'give one of them another "name:".')
    return plans


def _run_one(plan: CasePlan, args: argparse.Namespace, log_path: Path | None, sinks: Sequence[Sink]) -> CaseOutcome:
    from rig.sequence.file import run_case

    try:
        result = run_case(plan, roles=args.role, bus=args.bus, clock=args.clock,
                          log_path=log_path if log_path is not None else False, sinks=sinks)
    except KeyboardInterrupt:
        return CaseOutcome(_stub(plan, Verdict.ABORTED, "aborted (SIGINT)"))
    except ConfigError as exc:  # a SequenceError at bind time, a rig config that does not load
        return CaseOutcome(_stub(plan, Verdict.ERROR, str(exc)), malformed=True)
    except Exception as exc:  # the test system broke: this case is an ERROR, the run goes on
        return CaseOutcome(_stub(plan, Verdict.ERROR, f"{type(exc).__name__}: {exc}"))
    return CaseOutcome(result.record, result.log_path, result.series)


def _write_outputs(args: argparse.Namespace, outcomes: Sequence[CaseOutcome], started: dt.datetime) -> bool:
    """JUnit and HTML as asked; False (after a one-line error) when one could not be written."""
    from rig.sequence.junit import write_junit
    from rig.sequence.report import write_report

    ok = True
    records = [o.record for o in outcomes]
    try:
        if args.junit:
            print(f"junit: {write_junit(records, args.junit, suite=JUNIT_SUITE, timestamp=started)}")
        if args.report:
            series = {o.record.id: o.series for o in outcomes if o.series}
            title = f"rig test {' '.join(args.paths)}"
            print(f"report: {write_report(records, args.report, title=title, series=series)}")
    except (ReportError, RigError) as exc:
        print(f"rig: error: {exc}", file=sys.stderr)
        ok = False
    return ok


def _live_server(args: argparse.Namespace) -> LiveServer | None:
    """``--live``: the stream's server, shared by the cases; it listens once the first case is built
    (with that case's channels), prints where and, with ``--live-wait``, waits for a client."""
    address = live_address(args)
    if address is None:
        return None
    from rig.live import LiveServer

    def on_listen(url: str) -> None:  # before the first case's first cycle
        print(live_line(url, address), flush=True)
        if args.live_wait is not None:
            wait_for_a_client(server.wait_for_client, args.live_wait)

    server = LiveServer(address, name="rig test", backlog=args.live_backlog, on_listen=on_listen)
    return server


def _test(args: argparse.Namespace) -> int:
    from rig.bus import parse_bus_spec

    if args.bus is not None:
        try:
            parse_bus_spec(args.bus)
        except BusError as exc:
            raise ConfigError(f"--bus: {exc}") from None
    for option, path in (("--junit", args.junit), ("--report", args.report)):
        if path is not None:
            _writable(option, path)
    plans = _plans(args.paths)
    chosen = select(plans, keyword=args.keyword, tags=args.tag)
    if not chosen:
        what = " and ".join(x for x in (f'-k "{args.keyword}"' if args.keyword is not None else "",
                                          f"--tag {', '.join(args.tag)}" if args.tag else "") if x)
        raise ConfigError(f"{what}: no case of the {len(plans)} found matches.")
    log_dir = _log_dir(args.log_dir) if args.log_dir else None
    names = log_names([p.id for p in chosen])
    colour = _use_colour(sys.stdout)
    started = dt.datetime.now()
    outcomes: list[CaseOutcome] = []
    progress = _Progress(sys.stderr, len(chosen)) if not args.quiet and sys.stderr.isatty() else None
    live = _live_server(args)
    if live is not None:
        from rig.live import LiveSink
    try:
        for i, (plan, name) in enumerate(zip(chosen, names, strict=True), 1):
            sinks: list[Sink] = [progress.begin(i, plan.id)] if progress is not None else []
            if live is not None:  # one server for every case: its clients stay subscribed
                sinks.append(LiveSink(server=live, late_wait_s=LATE_WAIT_S if args.live_wait is not None else None))
            outcome = _run_one(plan, args, log_dir / name if log_dir is not None else None, sinks)
            outcomes.append(outcome)
            if progress is not None:
                progress.clear()
            if not args.quiet:
                print("\n".join(case_lines(outcome, colour=colour)), flush=True)
            if outcome.record.verdict is Verdict.ABORTED:
                break
    finally:
        if progress is not None:
            progress.close()
        if live is not None:
            live.close()
    left = len(chosen) - len(outcomes)
    if not args.quiet:
        print()
    print("\n".join(verdict_table(outcomes, colour=colour)))
    if live is not None:
        print(live.report().line())
    if left:
        print(f"rig test: aborted; {left} case{'' if left == 1 else 's'} not run")
    written = _write_outputs(args, outcomes, started)
    code = exit_code(outcomes)
    if not written and code in (EXIT_PASSED, EXIT_FAILED):
        return EXIT_ERROR
    return code
