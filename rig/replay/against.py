"""A logged bench test replayed against the models (``--against``) or a controller (``--controller``).

    rig replay LOG --against CONFIG    [--roles plant] [--limits L.yaml] [--junit X] [--report R] [-o OUT]
    rig replay LOG --controller CONFIG [--roles ecu]   [--limits L.yaml] ...
    rig replay DAQ.csv --against CONFIG --signal-map MAP.yaml ...

**Model replay** (``--against``): the frames the log's other side sent (the ECU's commands) drive
the config's plant models cycle by cycle in virtual time, and what the models send is compared
with what the bench sent (the recorded responses). **Controller replay** (``--controller``): the
recorded sensor signals drive the config's controller, and its commands are compared with the
recorded ones: a regression test of a controller change against a real run.

The run. The config is bound for the *live roles* (``--roles``; default: ``--against`` the role
named ``plant``, ``--controller`` every other role that is no gateway, the naming of every shipped
config and of ``rig run --role``) on a private ``local:`` bus, in virtual time, with the config's
``faults:`` left out (they describe a run of the rig, not the models; the output says how many)
and ``--param NODE.NAME=VALUE`` overrides applied (a mistuned model, a changed gain). A
:class:`~rig.replay.feed.ReplayFeed` sends the log's *outside* frames
(:func:`~rig.replay.feed.outside_index`: the messages the live roles receive and none of them
sends) before RX of each cycle; the run lasts as long as the log. A frame logged within half a
cycle of cycle k's instant is received at cycle k + 1, as in the original run (the feed's cycle
rule), so the log-time jitter of a wall-clock recording never moves a frame a cycle early or late. The virtual clock's epoch is the log's start, so ``-o OUT.mcap`` (the replay's
own log) has the log's time base.

What is compared: every signal a node of a live role writes (node outputs; rest-bus constants and
E2E counter/CRC are not) whose message the log has. Recorded values are the log's frames of that
message decoded with the config's DBC (every log format works, the receiver's view); simulated
values are the live roles' transmitted frames. Both on one time base: schedule time [ns], 0 = the
log's start. :func:`rig.replay.compare.compare` gives RMSE, max error, delay, steady-state error;
:mod:`rig.replay.limits` judges them.

Records. One :class:`~rig.sequence.records.CaseRecord` per replay: step 0 ``replay`` (the run:
PASS, or INCONCLUSIVE when the log was damaged or frames of a compared message did not decode:
what could be read was compared; INCONCLUSIVE also when nothing could be compared; ABORTED on
Ctrl-C), then one step ``compare`` per signal with its four measurements. JUnit (``--junit``) and
the HTML report (``--report``, each signal's logged and simulated values overlaid, one panel per
unit) are written from it, as ``rig test`` writes them.

Exit codes of :func:`run_cli`: 0 every verdict passed; 1 a verdict failed, the log was damaged or
nothing was compared; 2 bad input (one line ``rig: error: ...``); 130/143 interrupted. Frames on
ids no DBC of the config knows are reported and skipped, never a crash.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final, TextIO

import numpy as np
import yaml

from rig.binding import REST_BUS, RunPlan, plan_run
from rig.clock import VirtualClock
from rig.codec import CompiledMessage
from rig.config import RigConfig, load_config
from rig.errors import CodecError, ConfigError
from rig.loop import Rig
from rig.model import Overrides, RigLoader
from rig.replay.compare import Comparison, Series, compare
from rig.replay.daq import DaqRecording, command_frames, load_signal_map, read_daq
from rig.replay.feed import ReplayFeed, outside_index, received_by_ns
from rig.replay.frames import FLAG_ERROR, FLAG_EXTENDED, FLAG_REMOTE, FrameTable
from rig.replay.limits import ReplayLimits, judge, load_limits
from rig.sequence.records import CaseRecord, MeasurementRecord, StepRecord
from rig.sequence.report import SeriesData
from rig.sequence.verdict import Verdict, combine
from rig.sinks import MemorySink, Sink

if TYPE_CHECKING:
    from rig.cli.progress import RunProgress

MODES: Final = ("against", "controller")
PLANT_ROLE: Final = "plant"
"""The role ``--against`` runs by default (the rig side of every shipped config)."""
MAX_PLOT_POINTS: Final = 20_000
"""The most points a series of the HTML report keeps (longer ones are decimated evenly)."""
EXIT_SIGNAL: Final[Mapping[str, int]] = {"SIGINT": 130, "SIGTERM": 143}
_channels = itertools.count()


@dataclass(frozen=True)
class ReplaySpec:
    """What to replay: the ``log`` (or a DAQ CSV with ``signal_map``), the ``config``, the
    ``mode`` ("against" / "controller"), the live ``roles`` (None: the mode's default), the
    ``limits`` file, node parameter overrides ``params`` (node -> name -> value), the replay's
    own MCAP log ``log_out``, the log format ``fmt`` (None: by suffix)."""

    log: Path
    config: Path
    mode: str = "against"
    roles: tuple[str, ...] | None = None
    limits: Path | None = None
    signal_map: Path | None = None
    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    log_out: Path | None = None
    fmt: str | None = None


@dataclass(frozen=True)
class SignalReplay:
    """One compared signal ``"Message.Signal"`` [``unit``]: its recorded and simulated series
    [ns since the log's start; signal unit], the comparison and its step record."""

    name: str
    unit: str
    recorded: Series
    simulated: Series
    comparison: Comparison
    step: StepRecord


@dataclass(frozen=True)
class ReplayResult:
    """A finished replay: the case record, every compared signal, the problems (one line each:
    log damage, frames skipped), the live ``roles``, the run's final ``stats`` (summary), the path
    of its own log (None without ``-o``), and ``notes`` (what was left out and why)."""

    case: CaseRecord
    signals: tuple[SignalReplay, ...]
    problems: tuple[str, ...]
    roles: tuple[str, ...]
    stats: Mapping[str, Any]
    log_path: Path | None
    notes: tuple[str, ...] = ()

    @property
    def verdict(self) -> Verdict:
        return self.case.verdict

    def series(self) -> dict[str, dict[str, SeriesData]]:
        """The report's series: per case id, ``"Msg.Sig (logged)"`` and ``"Msg.Sig (sim)"`` [s]."""
        out: dict[str, SeriesData] = {}
        for s in self.signals:
            for label, ser in (("logged", s.recorded), ("sim", s.simulated)):
                if len(ser):
                    out[f"{s.name} ({label})"] = _series_data(ser, s.unit)
        return {self.case.id: out}


def _series_data(s: Series, unit: str) -> SeriesData:
    t, v = s.t_ns, s.values
    if len(t) > MAX_PLOT_POINTS:
        idx = np.linspace(0, len(t) - 1, MAX_PLOT_POINTS).astype(np.intp)
        t, v = t[idx], v[idx]
    return SeriesData([float(x) / 1e9 for x in t], [float(x) for x in v], unit)


# ---------------------------------------------------------------------------------- the live side
def default_roles(config: RigConfig, mode: str) -> list[str]:
    """The live roles of ``mode`` when ``--roles`` is not given (see the module docstring)."""
    if mode == "against":
        if PLANT_ROLE not in config.roles:
            raise ConfigError(f'{config.path}: no role "{PLANT_ROLE}" to replay the models of (roles: '
                              f'{", ".join(config.roles)}); name the live roles with --roles.')
        return [PLANT_ROLE]
    roles = [r for r, rc in config.roles.items() if r != PLANT_ROLE and rc.gateway is None and rc.nodes]
    if not roles:
        raise ConfigError(f'{config.path}: no controller role (a role other than "{PLANT_ROLE}" with nodes); '
                          "name the live roles with --roles.")
    return roles


def apply_params(config: RigConfig, params: Mapping[str, Mapping[str, Any]]) -> None:
    """Node parameter overrides (node -> name -> value) onto ``config``'s nodes, blamed on
    ``--param`` in errors."""
    for node, values in params.items():
        nc = config.nodes.get(node)
        if nc is None:
            raise ConfigError(f'--param {node}: unknown node "{node}" (nodes of {config.path}: '
                              f'{", ".join(config.nodes)}).')
        if isinstance(nc.params, str | Path):
            raise ConfigError(f'--param {node}: node "{node}" takes its parameters from the file {nc.params}; '
                              "override them there.")
        base = dict(nc.params) if nc.params else {}
        nc.params = Overrides({**base, **values}, f"--param {node}")


def parse_param(text: str) -> tuple[str, str, Any]:
    """``NODE.NAME=VALUE`` (VALUE a YAML scalar or list: ``200``, ``1.5e3``, ``true``, ``[1, 2]``)."""
    head, eq, value = text.partition("=")
    node, dot, name = head.strip().partition(".")
    if not eq or not dot or not node or not name or not value.strip():
        raise ConfigError(f'--param: expected NODE.NAME=VALUE (e.g. fms.pph_per_volt=200), but got "{text}".')
    try:
        parsed = yaml.load(value, Loader=RigLoader)
    except yaml.YAMLError:
        raise ConfigError(f'--param {head.strip()}: cannot read the value "{value}" (a number, true/false, '
                          "a string or a [list]).") from None
    return node, name, parsed


@dataclass(frozen=True)
class _Compared:
    message: CompiledMessage
    signal: str
    unit: str

    @property
    def name(self) -> str:
        return f"{self.message.name}.{self.signal}"


def _compared(plan: RunPlan) -> list[_Compared]:
    """Every signal a node of a live role writes (in plan order), E2E signals left out."""
    out: dict[str, _Compared] = {}
    for rp in plan.roles:
        for tp in rp.tx:
            spec = tp.e2e
            skip = {spec.crc_signal, spec.counter_signal} if spec is not None else set()
            written = {o.ref.signal for n in rp.nodes for o in n.outputs if o.ref.message == tp.name}
            if tp.writers == (REST_BUS,):
                continue
            for sig in tp.db_message.signals:
                if sig.name in written and sig.name not in skip:
                    c = _Compared(tp.message, sig.name, str(sig.unit or ""))
                    out.setdefault(c.name, c)
    return list(out.values())


def _known_ids(plan: RunPlan) -> dict[tuple[int, bool], CompiledMessage]:
    return {(m.frame_id, bool(m.is_extended_frame)): m for m in plan.messages.values()}


def _unknown_frames(table: FrameTable, plan: RunPlan) -> str | None:
    """One line on the data frames whose id no DBC of the config knows (None when there are none)."""
    if not len(table):
        return None
    known = _known_ids(plan)
    data = (table.flags & (FLAG_ERROR | FLAG_REMOTE)) == 0
    ext = (table.flags & FLAG_EXTENDED) != 0
    mask = data.copy()
    for ident, is_ext in known:
        mask &= ~((table.arbitration_id == ident) & (ext == is_ext))
    n = int(np.count_nonzero(mask))
    if not n:
        return None
    ids = sorted({(int(i), bool(e)) for i, e in zip(table.arbitration_id[mask], ext[mask], strict=True)})
    shown = ", ".join(f"0x{i:X}" for i, _ in ids[:8]) + (f" and {len(ids) - 8} more" if len(ids) > 8 else "")
    dbcs = ", ".join(d.path.name for d in plan.databases)
    return f"{table.source}: {n} frame(s) on {len(ids)} id(s) no DBC of the config knows ({shown}; DBC: {dbcs}): skipped"


def _recorded(table: FrameTable, signals: Sequence[_Compared]) -> tuple[dict[str, Series], list[str]]:
    """Each signal's values decoded from the log's frames of its message [ns since the log's
    start; signal unit], and one problem line per message with frames that did not decode."""
    out: dict[str, Series] = {}
    problems: list[str] = []
    by_msg: dict[str, list[_Compared]] = {}
    for c in signals:
        by_msg.setdefault(str(c.message.name), []).append(c)
    data = (table.flags & (FLAG_ERROR | FLAG_REMOTE)) == 0
    ext = (table.flags & FLAG_EXTENDED) != 0
    for name, cs in by_msg.items():
        msg = cs[0].message
        rows = np.flatnonzero(data & (table.arbitration_id == msg.frame_id) & (ext == bool(msg.is_extended_frame)))
        times: list[int] = []
        values: dict[str, list[float]] = {c.signal: [] for c in cs}
        bad = 0
        first_bad = ""
        for i in rows:
            try:
                decoded = msg.decode(table.payload(int(i)))
                got = [float(decoded[c.signal]) for c in cs]
            except (CodecError, KeyError, TypeError, ValueError) as exc:
                bad += 1
                if not first_bad:
                    first_bad = f"at {(int(table.t_ns[i]) - table.start_ns) / 1e9:.3f} s: {exc}"
                continue
            times.append(int(table.t_ns[i]) - table.start_ns)
            for c, v in zip(cs, got, strict=True):
                values[c.signal].append(v)
        if bad:
            problems.append(f'{table.source}: {bad} of {len(rows)} frame(s) of message "{name}" do not decode '
                            f"with the config's DBC (first {first_bad}): skipped")
        if times:
            t = np.asarray(times, dtype=np.int64)
            for c in cs:
                out[c.name] = Series(t, np.asarray(values[c.signal], dtype=np.float64))
    return out, problems


def _simulated(sink: MemorySink, signals: Sequence[_Compared], epoch_ns: int) -> dict[str, Series]:
    """Each signal as the live roles sent it [ns of schedule time; signal unit]."""
    wanted: dict[str, list[_Compared]] = {}
    for c in signals:
        wanted.setdefault(str(c.message.name), []).append(c)
    times: dict[str, list[int]] = {m: [] for m in wanted}
    values: dict[str, list[float]] = {c.name: [] for c in signals}
    for rec in sink.signal_records:
        cs = wanted.get(rec.name)
        if cs is None:
            continue
        times[rec.name].append(rec.log_ns - epoch_ns)
        for c in cs:
            v = rec.values.get(c.signal)
            values[c.name].append(float(v) if isinstance(v, int | float) else math.nan)
    return {c.name: Series(np.asarray(times[str(c.message.name)], dtype=np.int64),
                           np.asarray(values[c.name], dtype=np.float64)) for c in signals}


# ---------------------------------------------------------------------------------- DAQ input
def _daq_input(spec: ReplaySpec, plan: RunPlan, compared: Sequence[_Compared]) -> tuple[FrameTable, dict[str, Series]]:
    """The DAQ CSV's command columns as frames and its response columns as recorded series; each
    column's role checked against the live roles (see :mod:`rig.replay.daq`)."""
    assert spec.signal_map is not None
    smap = load_signal_map(spec.signal_map, plan.messages)
    sent = plan.local_tx
    outside = {x.name for r in plan.roles for x in r.rx if not x.local}
    comparable = {c.name for c in compared}
    commands: list[str] = []
    responses: list[str] = []
    for col in smap.columns:
        m = col.signal.message
        natural = "response" if m in sent else "command" if m in outside else None
        if natural is None:
            raise ConfigError(f'{col.pos}: column "{col.column}": no live role ({", ".join(plan.role_names)}) '
                              f'sends or receives message "{m}"; the replay cannot use it.')
        role = col.role or natural
        if role != natural:
            why = "send" if natural == "response" else "receive from outside"
            raise ConfigError(f'{col.pos}: column "{col.column}": role {role}, but the live roles {why} '
                              f'"{m}" (a {natural}).')
        if role == "response" and str(col.signal) not in comparable:
            raise ConfigError(f'{col.pos}: column "{col.column}": no node of the live roles writes "{col.signal}" '
                              f'(compared: {", ".join(sorted(comparable)) or "none"}).')
        (commands if role == "command" else responses).append(col.column)
    daq: DaqRecording = read_daq(spec.log, smap, plan.messages, commands)
    table = command_frames(daq, commands, plan.messages)
    recorded = {str(smap.column(c).signal): daq.series(c) for c in responses}
    return table, recorded


# ---------------------------------------------------------------------------------- the replay
def _duration_ns(table: FrameTable, recorded: Mapping[str, Series], period_ns: int) -> int:
    """The log's length [ns] rounded up to whole cycles, plus one: the last frame is received."""
    ends = [int(table.t_ns[-1]) - table.start_ns] if len(table) else []
    ends += [int(s.t_ns[-1]) for s in recorded.values() if len(s)]
    return received_by_ns(max(ends, default=0), period_ns)


def replay(spec: ReplaySpec, progress: RunProgress | None = None) -> ReplayResult:
    """Run the replay of ``spec`` (see the module docstring). Bad input raises one-line
    :class:`RigError` subclasses before anything runs; a node failing mid-run raises RunError.
    ``progress``: a progress line's sink, told the replay's length and fed the run's stats windows."""
    if spec.mode not in MODES:
        raise ConfigError(f'replay mode must be one of {", ".join(MODES)}, but got "{spec.mode}".')
    if spec.log_out is not None and spec.log_out.resolve() == Path(spec.log).resolve():
        raise ConfigError(f"-o {spec.log_out}: Expected an output log other than the replayed log.")
    limits = load_limits(spec.limits) if spec.limits is not None else ReplayLimits()
    config = load_config(spec.config)
    notes: list[str] = []
    if config.faults:
        notes.append(f"{config.path}: {len(config.faults)} fault(s) of the config left out (a replay runs "
                     "the models, not the bench's faults)")
        config = replace(config, faults=[])
    apply_params(config, spec.params)
    roles = list(spec.roles) if spec.roles else default_roles(config, spec.mode)
    plan = plan_run(config, roles=roles, bus=f"local:replay-{os.getpid()}-{next(_channels)}", clock="virtual")
    compared = _compared(plan)
    comparable = {c.name for c in compared}
    for name, sl in limits.signals.items():
        if name not in comparable:
            raise ConfigError(f'{sl.pos}: limits for "{name}", but no node of the live roles '
                              f'({", ".join(plan.role_names)}) writes it (compared: {", ".join(sorted(comparable)) or "none"}).')

    problems: list[str] = []
    if spec.signal_map is not None:
        table, recorded = _daq_input(spec, plan, compared)
    else:
        from rig.replay.source import load_frames

        table = load_frames(spec.log, fmt=spec.fmt)
        problems += table.problems
        recorded, decode_problems = _recorded(table, compared)
        problems += decode_problems
        unknown = _unknown_frames(table, plan)
        if unknown:
            notes.append(unknown)
    damaged = bool(problems)

    period = plan.period_ns
    until = _duration_ns(table, recorded, period)
    clock = VirtualClock(epoch_origin_ns=table.start_ns)
    epoch = clock.epoch_ns(clock.now_ns())
    sink = MemorySink()
    index = outside_index(table, plan)
    feed = ReplayFeed(table, index)  # a frame logged at cycle k's instant is received at k + 1
    sinks: list[Sink] = [sink]
    if progress is not None:
        progress.duration_s = until / 1e9
        sinks.append(progress)
    with Rig(plan, clock=clock, feeds=[feed], sinks=sinks, log_path=spec.log_out) as rig:
        result = rig.run(until_ns=until)
        stats = result.stats.summary()
        log_path = rig.log_path
    simulated = _simulated(sink, compared, epoch)

    overrides = [f"{node}.{k}={v}" for node, values in spec.params.items() for k, v in values.items()]
    case_id = f"{Path(spec.log).name} {spec.mode} {config.name}" + (f"[{','.join(overrides)}]" if overrides else "")
    stopped = str(stats.get("stopped_by", ""))
    replayed = int(stats.get("frames_replayed", feed.sent))
    missing = [c.name for c in compared if c.name not in recorded and not limits.of(c.name)]
    if missing:
        notes.append(f"not in the log, not compared: {', '.join(missing)}")
    to_compare = [c for c in compared if c.name in recorded or limits.of(c.name)]
    steps: list[StepRecord] = []
    signals: list[SignalReplay] = []
    for i, c in enumerate(to_compare, start=1):
        rec = recorded.get(c.name, Series.empty())
        sim = simulated.get(c.name, Series.empty())
        cmp = compare(rec, sim, settle_s=limits.settle_s, max_delay_s=limits.max_delay_s)
        ms = judge(cmp, c.name, c.unit, limits.of(c.name), step=i)
        verdict = combine(m.verdict for m in ms)
        failed = [m.name.rsplit(" ", 1)[-1] for m in ms if m.verdict is not Verdict.PASS]
        message = f"outside limits: {', '.join(failed)}" if failed else (cmp.reason or "")
        t0, t1 = (cmp.t_start_ns, cmp.t_end_ns) if cmp.n else (0, until)
        step = StepRecord(case_id, i, c.name, "compare", verdict, t0, t1, message=message, measurements=ms)
        steps.append(step)
        signals.append(SignalReplay(c.name, c.unit, rec, sim, cmp, step))

    if stopped in EXIT_SIGNAL:
        run_verdict, run_msg = Verdict.ABORTED, f"stopped by {stopped}"
    elif damaged:
        run_verdict = Verdict.INCONCLUSIVE
        run_msg = f"the log is damaged: {problems[0]}" + (f" (+{len(problems) - 1} more)" if len(problems) > 1 else "")
    elif not to_compare:
        run_verdict = Verdict.INCONCLUSIVE
        run_msg = (f"nothing compared: the log has none of the signals the live roles send "
                   f"({', '.join(c.name for c in compared) or 'none'})")
    else:
        run_verdict = Verdict.PASS
        run_msg = f"{replayed} frame(s) replayed into roles {', '.join(plan.role_names)}, {len(to_compare)} signal(s) compared"
    run_step = StepRecord(case_id, 0, "replay", "replay", run_verdict, 0, until, message=run_msg)
    all_steps = (run_step, *steps)
    measurements: tuple[MeasurementRecord, ...] = tuple(m for s in steps for m in s.measurements)
    params = {"log": str(spec.log), "config": str(spec.config), "mode": spec.mode, "roles": ",".join(plan.role_names)}
    for node, values in spec.params.items():
        for k, v in values.items():
            params[f"{node}.{k}"] = str(v)
    case = CaseRecord(case_id, f"replay {spec.mode} {config.name}", params, ("replay", spec.mode),
                      combine(s.verdict for s in all_steps), 0, until, all_steps, measurements,
                      error=run_msg if run_verdict is Verdict.ABORTED else "")
    return ReplayResult(case, tuple(signals), tuple(problems), tuple(plan.role_names), stats, log_path, tuple(notes))


# ---------------------------------------------------------------------------------- output
def _fmt(v: float, digits: int = 4) -> str:
    return f"{v:.{digits}g}" if math.isfinite(v) else "-"


def format_table(result: ReplayResult) -> str:
    """The short table ``rig replay`` prints: signal, unit, RMSE, max error, delay [s], steady
    state, verdict; one line per compared signal."""
    rows = [("signal", "unit", "RMSE", "max error", "delay [s]", "steady state", "verdict")]
    for s in result.signals:
        c = s.comparison
        delay = f"{c.delay_s:.3f}" if math.isfinite(c.delay_s) else "-"
        rows.append((s.name, s.unit or "-", _fmt(c.rmse), _fmt(c.max_error), delay, _fmt(c.steady_state),
                     s.step.verdict.value.upper()))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = []
    for r in rows:
        cells = [r[0].ljust(widths[0]), r[1].ljust(widths[1])]
        cells += [r[i].rjust(widths[i]) for i in range(2, 6)]
        cells.append(r[6])
        lines.append("  ".join(cells))
    return "\n".join(lines)


def print_result(result: ReplayResult, out: TextIO, *, quiet: bool = False) -> None:
    """What ``rig replay --against|--controller`` prints: a header with the run and its notes
    (not when ``quiet``), the table, the measurements outside their limits, the verdict."""
    case = result.case
    run = case.steps[0]
    if not quiet:
        print(f"replay {case.id}: roles {', '.join(result.roles)}, {case.duration_s:.3f} s; {run.message}", file=out)
        for line in (*result.problems, *result.notes):
            print(f"  note: {line}", file=out)
    if result.signals:
        print(format_table(result), file=out)
    for s in result.signals:
        for m in s.step.measurements:
            if m.verdict is not Verdict.PASS:
                print(f"  {m.name} = {_fmt(m.value, 6)} {m.unit} outside {m.limits}"
                      + (f" ({m.message})" if m.message else ""), file=out)
    print(f"verdict: {case.verdict.value.upper()}", file=out)


# ---------------------------------------------------------------------------------- CLI
def spec_from_args(args: argparse.Namespace) -> ReplaySpec:
    mode = "against" if getattr(args, "against", None) else "controller"
    config = args.against if mode == "against" else args.controller
    params: dict[str, dict[str, Any]] = {}
    for text in getattr(args, "param", None) or []:
        node, name, value = parse_param(text)
        params.setdefault(node, {})[name] = value
    return ReplaySpec(
        log=Path(args.log), config=Path(config), mode=mode,
        roles=tuple(r for item in args.roles for r in item.split(",") if r) if getattr(args, "roles", None) else None,
        limits=Path(args.limits) if getattr(args, "limits", None) else None,
        signal_map=Path(args.signal_map) if getattr(args, "signal_map", None) else None,
        params=params,
        log_out=Path(args.output) if getattr(args, "output", None) else None,
        fmt=getattr(args, "format", None),
    )


def run_cli(args: argparse.Namespace) -> int:
    """``rig replay LOG --against|--controller CONFIG ...``: run, print the table, write the
    reports; the exit code (see the module docstring)."""
    from rig.sequence.junit import write_junit
    from rig.sequence.report import write_report

    spec = spec_from_args(args)
    if getattr(args, "quiet", False) or not sys.stdout.isatty():
        result = replay(spec)
    else:  # the virtual-time run's line: log time replayed / the log's length, real-time factor, ...
        from rig.cli.progress import ProgressLine, RunProgress

        progress = RunProgress(None, label=f"rig replay {spec.mode}")
        with ProgressLine(sys.stdout, progress.render, name="rig-replay-progress"):
            result = replay(spec, progress)
    print_result(result, sys.stdout, quiet=bool(getattr(args, "quiet", False)))
    if getattr(args, "junit", None):
        write_junit([result.case], args.junit, suite=f"rig replay {spec.mode}")
    if getattr(args, "report", None):
        write_report([result.case], args.report, title=f"Replay: {spec.log.name} {spec.mode} {spec.config.name}",
                     series=result.series())
    stopped = str(result.stats.get("stopped_by", ""))
    if stopped in EXIT_SIGNAL:
        return EXIT_SIGNAL[stopped]
    return 0 if result.verdict is Verdict.PASS else 1


__all__ = ["MODES", "PLANT_ROLE", "ReplayResult", "ReplaySpec", "SignalReplay", "apply_params",
           "default_roles", "format_table", "parse_param", "replay", "run_cli", "spec_from_args"]
