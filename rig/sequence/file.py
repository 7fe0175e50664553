"""Sequence files (``*.seq.yaml``): the loader, the parameter grid and the runner of one case.

A sequence file is a thin layer over :class:`rig.sequence.case.Case`::

    name: emfs_fuel pla steps             # optional, default: the file stem without .seq
    rig: ../configs/emfs_fuel.yaml        # required, relative to this file
    roles: [plant, ecu]                   # optional, default: every role of the config
    params: {decu: {pla_rate_deg_s: 100}} # optional node parameter overrides
    tags: [emfs, fuel]
    parameters: {pla_deg: [30, 60]}       # a grid: every combination is a case, id "name[pla_deg=30]"
    preconditions: [{condition: "EMFS_Fuel.$valid == 1", timeout_s: 2}]
    constraints: [{name: no timeouts, condition: "stats.timeouts == 0"}]
    setup: [<step>, ...]
    steps: [<step>, ...]
    teardown: [<step>, ...]               # runs once, whatever happened

A case runs ``setup``, then checks the ``preconditions`` (INCONCLUSIVE when one does not hold),
then watches the ``constraints`` on every cycle until the case ends, runs ``steps`` and finally
``teardown``. A step is a mapping with one key naming its kind (see :data:`STEP_KINDS`) and the
options ``name`` (the label of its record), ``continue_on_fail`` (default false: a failed step
ends the setup and steps; teardown runs every step whatever fails) and ``retry: N`` (a failed step
is run up to N more times; every attempt is recorded with its number). A ``suspend`` or ``call``
block fails when one of its steps failed without ``continue_on_fail``; its ``retry`` runs the
whole block again.

Parameters are substituted in every string of ``params``, ``preconditions``, ``constraints``,
``setup``, ``steps`` and ``teardown``: ``"{pla_deg}"`` alone becomes the value itself (a number
stays a number), ``"abs(X - {pla_deg})"`` gets its text; ``{{`` and ``}}`` are braces.

Everything a user can get wrong is a :class:`SequenceError` of one line ``FILE:LINE:COL: ...``:
:func:`load_sequence` checks the document (YAML, keys, types, expressions, sub-sequences,
stimulus files, for every point of the grid) and :func:`run_case` checks every signal, node
input and fault against the built rig before its first cycle, so a malformed case never runs
half-way.
"""

from __future__ import annotations

import bisect
import contextlib
import csv
import inspect
import io
import itertools
import math
import os
import re
import stat
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, ClassVar, Final

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from rig.binding import check_fault, plan_run, signal_range
from rig.bus import parse_bus_spec
from rig.config import RigConfig, load_config
from rig.errors import ConfigError, RigError
from rig.faults import Fault, FaultHandle, Ramp, SetValue, make_fault
from rig.loop import Rig
from rig.model import MAX_YAML_BYTES, Overrides, RigLoader
from rig.sequence.case import STATS_NAMES, Case, signal_choices, value_getter
from rig.sequence.errors import SequenceError, SourcePos
from rig.sequence.expr import Expr, parse_expr
from rig.sequence.measure import KINDS, Limits, MeasurementSpec, create
from rig.sequence.records import CaseRecord
from rig.sequence.report import SeriesData
from rig.sequence.verdict import Verdict
from rig.sinks import Sink
from rig.view import RigView

__all__ = [
    "MAX_CASES",
    "MAX_SERIES_POINTS",
    "STEP_KINDS",
    "CallStep",
    "CaseBody",
    "CasePlan",
    "CaseResult",
    "ClearStep",
    "Condition",
    "Constraint",
    "FaultStep",
    "HoldStep",
    "LogStep",
    "MeasureAllStep",
    "MeasureStep",
    "NodeParams",
    "PlayStep",
    "Precondition",
    "RampStep",
    "ReleaseStep",
    "SequenceFile",
    "SetStep",
    "Step",
    "Stimulus",
    "SuspendStep",
    "Target",
    "WaitStep",
    "WaitUntilStep",
    "expand",
    "find_sequences",
    "load_sequence",
    "run_case",
]

SUFFIX: Final = ".seq.yaml"
STEP_KINDS: Final = ("set", "ramp", "release", "wait", "wait_until", "hold", "log", "measure", "fault",
                     "clear", "suspend", "call", "play")
"""The step kinds, each the one key of a step that names it."""
STEP_OPTIONS: Final = ("name", "continue_on_fail", "retry")
MAX_RETRY: Final = 100
MAX_CASES: Final = 10_000
"""The most cases one parameter grid may have."""
MAX_SERIES_POINTS: Final = 20_000
"""The most points a series of :class:`CaseResult` keeps per signal (older ones are decimated)."""
MAX_CSV_BYTES: Final = 64 * 1024 * 1024
MAX_CSV_ROWS: Final = 1_000_000
MAX_TIME_S: Final = 1e7

_TOP_KEYS: Final = ("name", "rig", "roles", "params", "tags", "parameters", "description", "preconditions",
                    "constraints", "setup", "steps", "teardown")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_BRACE = re.compile(r"\{\{|\}\}|\{([^{}]*)\}|[{}]")
_YAML: Final = "tag:yaml.org,2002:"
_MAP_TAG: Final = f"{_YAML}map"
_SEQ_TAG: Final = f"{_YAML}seq"
_SCALAR_TAGS: Final = {f"{_YAML}{t}" for t in ("str", "int", "float", "bool", "null")}


# ---------------------------------------------------------------------------------- YAML with places
@dataclass(frozen=True)
class _Y:
    """A YAML value with its place: ``value`` is a scalar, ``list[_Y]`` or ``dict[str, _Y]``;
    ``pos`` is where it starts (a string: its first character); ``keys`` the place of each key."""

    value: Any
    pos: SourcePos
    keys: Mapping[str, SourcePos] = field(default_factory=dict)


def _show(value: Any) -> str:
    """A value as a message shows it (at most 60 characters)."""
    if isinstance(value, _Y):
        value = _plain(value)
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _plain(y: _Y) -> Any:
    if isinstance(y.value, dict):
        return {k: _plain(v) for k, v in y.value.items()}
    if isinstance(y.value, list):
        return [_plain(v) for v in y.value]
    return y.value


def _tag(tag: str) -> str:
    return "!!" + tag[len(_YAML):] if tag.startswith(_YAML) else tag


class _Reader:
    """Turns a composed YAML node graph into :class:`_Y` values: only plain YAML (mappings with
    string keys, lists, strings, numbers, true/false, null)."""

    def __init__(self, file: str, text: str, loader: RigLoader) -> None:
        self.file = file
        self.lines = text.splitlines()
        self.loader = loader

    def at(self, node: Node) -> SourcePos:
        return SourcePos(self.file, node.start_mark.line + 1, node.start_mark.column + 1)

    def content_at(self, node: ScalarNode) -> SourcePos:
        """Where the text of a scalar starts (inside its quotes; a block scalar's first line)."""
        pos = self.at(node)
        if node.style in ('"', "'"):
            return pos.shifted(1)
        if node.style in ("|", ">"):
            line = node.start_mark.line + 1  # 0-based index of the first content line
            text = self.lines[line] if line < len(self.lines) else ""
            return SourcePos(self.file, line + 1, len(text) - len(text.lstrip(" ")) + 1)
        return pos

    def read(self, node: Node) -> _Y:
        allowed = _MAP_TAG if isinstance(node, MappingNode) else _SEQ_TAG if isinstance(node, SequenceNode) else None
        if allowed is not None and node.tag != allowed:
            raise SequenceError(self.at(node), f'YAML tag "{_tag(node.tag)}" is not allowed (only plain YAML: '
                                               "mappings, lists, strings, numbers, true/false, null).")
        if isinstance(node, MappingNode):
            values: dict[str, _Y] = {}
            keys: dict[str, SourcePos] = {}
            for key_node, value_node in node.value:
                if key_node.tag == f"{_YAML}merge":
                    raise SequenceError(self.at(key_node), "merge keys (<<) are not allowed in a sequence file.")
                key = self.read(key_node)
                if not isinstance(key.value, str):
                    raise SequenceError(key.pos, f"expected a key that is a string, but got {_show(key.value)}.")
                values[key.value] = self.read(value_node)
                keys[key.value] = self.at(key_node)
            return _Y(values, self.at(node), keys)
        if isinstance(node, SequenceNode):
            return _Y([self.read(n) for n in node.value], self.at(node))
        assert isinstance(node, ScalarNode)
        if node.tag not in _SCALAR_TAGS:
            raise SequenceError(self.at(node), f'YAML tag "{_tag(node.tag)}" is not allowed (only plain YAML: '
                                               "mappings, lists, strings, numbers, true/false, null).")
        value = self.loader.construct_object(node)
        if isinstance(value, float) and not math.isfinite(value):
            raise SequenceError(self.at(node), f"expected a finite number, but got {node.value}.")
        return _Y(value, self.content_at(node) if isinstance(value, str) else self.at(node))


def _read_yaml(path: Path) -> tuple[_Y, str]:
    """The document of a sequence file and its text; every error one line ``file:line:col: ...``."""
    file = str(path)
    try:
        with path.open("rb") as f:
            data = f.read(MAX_YAML_BYTES + 1)
            info = os.fstat(f.fileno())
    except OSError as exc:
        raise SequenceError(SourcePos(file), f"cannot read sequence file: {exc.strerror or exc}.") from None
    if len(data) > MAX_YAML_BYTES:
        got = f"{info.st_size} bytes" if stat.S_ISREG(info.st_mode) else "more"
        raise SequenceError(SourcePos(file), f"expected a sequence file of at most {MAX_YAML_BYTES} bytes, "
                                             f"but got {got}.")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise SequenceError(SourcePos(file, line, col), f"expected UTF-8, but got byte "
                                                        f"0x{data[exc.start]:02X}.") from None
    loader = RigLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            raise SequenceError(SourcePos(file, 1, 1), "the sequence file is empty (it needs at least rig:).")
        return _Reader(file, text, loader).read(node), text
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = SourcePos(file, mark.line + 1, mark.column + 1) if mark is not None else SourcePos(file)
        problem = exc.problem or str(exc).splitlines()[0]
        if exc.context and problem.startswith("but "):
            problem = f"{exc.context}, {problem}"
        raise SequenceError(where, f"YAML error: {problem}.") from None
    except yaml.YAMLError as exc:
        raise SequenceError(SourcePos(file), f"YAML error: {str(exc).splitlines()[0]}.") from None
    except RecursionError:
        raise SequenceError(SourcePos(file), "YAML error: collections nested too deep to read.") from None
    finally:
        loader.dispose()


# ------------------------------------------------------------------------------ parameter substitution
def _fmt(value: Any) -> str:
    """A parameter value as text: in an id, a record, or substituted into a string."""
    if isinstance(value, float):
        return repr(value)
    return str(value)


@dataclass(frozen=True)
class _Segment:
    """A run of a substituted string: from ``out`` in the result, ``src`` in the text as written;
    ``literal`` False for a parameter's value (every character of it maps to the placeholder)."""

    out: int
    src: int
    literal: bool


def _substitute(text: str, pos: SourcePos, params: Mapping[str, Any]) -> tuple[Any, tuple[_Segment, ...]]:
    """``text`` with ``{name}`` replaced by parameter values (the value itself when ``text`` is
    just ``{name}``), and the map from the result's characters back to the text's."""

    def where(i: int) -> SourcePos:
        return pos if "\n" in text[:i] else pos.shifted(i)

    def value(m: re.Match[str]) -> Any:
        name = m.group(1).strip()
        if not _NAME.fullmatch(name):
            raise SequenceError(where(m.start()), f'expected a parameter name in "{m.group()}" (write {{{{ '
                                                  "and }} for braces).")
        if name not in params:
            known = ", ".join(params) or "none"
            raise SequenceError(where(m.start()), f'unknown parameter "{name}" in "{m.group()}" '
                                                  f"(parameters: {known}).")
        return params[name]

    if "{" not in text and "}" not in text:
        return text, ()
    whole = _BRACE.fullmatch(text)
    if whole is not None and whole.group(1) is not None:
        return value(whole), ()
    out: list[str] = []
    segments = [_Segment(0, 0, True)]
    length = last = 0
    for m in _BRACE.finditer(text):
        out.append(text[last:m.start()])
        length += m.start() - last
        token = m.group()
        if token in ("{{", "}}"):
            piece = token[0]
        elif m.group(1) is None:
            raise SequenceError(where(m.start()), f'unmatched "{token}" (write {{{{ and }}}} for braces).')
        else:
            piece = _fmt(value(m))
        segments.append(_Segment(length, m.start(), token in ("{{", "}}")))
        out.append(piece)
        length += len(piece)
        last = m.end()
        segments.append(_Segment(length, last, True))
    out.append(text[last:])
    return "".join(out), tuple(segments)


def _source_offset(segments: tuple[_Segment, ...], offset: int) -> int:
    """Where character ``offset`` of a substituted string was in the text as written."""
    seg = segments[0]
    for s in segments:
        if s.out > offset:
            break
        seg = s
    return seg.src + (offset - seg.out if seg.literal else 0)


def _message(err: SequenceError) -> str:
    text = str(err)
    prefix = f"{err.pos}: "
    return text[len(prefix):] if text.startswith(prefix) else text


# ------------------------------------------------------------------------------------- the steps
@dataclass(frozen=True)
class Condition:
    """An expression as run: ``text`` after parameter substitution, ``pos`` where it is written,
    ``expr`` it parsed (errors of binding are placed back in the file by :meth:`place`)."""

    text: str
    pos: SourcePos
    expr: Expr
    segments: tuple[_Segment, ...] = field(default=(), repr=False)

    def place(self, err: SequenceError) -> SequenceError:
        """``err`` (of this expression's text as substituted) at its place in the file as written."""
        return _place(err, self.pos, self.segments)


def _place(err: SequenceError, pos: SourcePos, segments: tuple[_Segment, ...]) -> SequenceError:
    at = err.pos
    if not segments or not isinstance(at, SourcePos) or at.line != pos.line or not pos.col or not at.col:
        return err
    return SequenceError(pos.shifted(_source_offset(segments, at.col - pos.col)), _message(err))


@dataclass(frozen=True)
class Target:
    """What a step forces: ``Message.Signal`` or a node input ``node.port`` / ``node:node.port``."""

    text: str
    pos: SourcePos


@dataclass(frozen=True, kw_only=True)
class Step:
    """A step of a case: ``pos`` of its kind key, ``label`` (``name:``), its options."""

    KIND: ClassVar[str] = ""
    pos: SourcePos
    label: str = ""
    continue_on_fail: bool = False
    retry: int = 0


@dataclass(frozen=True, kw_only=True)
class SetStep(Step):
    KIND: ClassVar[str] = "set"
    target: Target
    value: float | str  # a choice name of the signal's value table


@dataclass(frozen=True, kw_only=True)
class RampStep(Step):
    KIND: ClassVar[str] = "ramp"
    target: Target
    to: float
    over_s: float


@dataclass(frozen=True, kw_only=True)
class ReleaseStep(Step):
    KIND: ClassVar[str] = "release"
    target: Target


@dataclass(frozen=True, kw_only=True)
class WaitStep(Step):
    KIND: ClassVar[str] = "wait"
    seconds: float


@dataclass(frozen=True, kw_only=True)
class WaitUntilStep(Step):
    KIND: ClassVar[str] = "wait_until"
    condition: Condition
    timeout_s: float


@dataclass(frozen=True, kw_only=True)
class HoldStep(Step):
    KIND: ClassVar[str] = "hold"
    condition: Condition
    duration_s: float


@dataclass(frozen=True, kw_only=True)
class LogStep(Step):
    KIND: ClassVar[str] = "log"
    text: str


@dataclass(frozen=True, kw_only=True)
class MeasureStep(Step):
    """A measurement of :data:`rig.sequence.measure.KINDS` over ``over_s`` [s] with limits."""

    KIND: ClassVar[str] = "measure"
    name: str
    kind: str
    over_s: float
    unit: str
    limits: Limits
    doc: str
    inputs: Mapping[str, Condition]
    params: Mapping[str, Any]


@dataclass(frozen=True, kw_only=True)
class MeasureAllStep(Step):
    """Several measurements over one window of ``over_s`` [s] (``measure: {over_s, measurements: [...]}``)."""

    KIND: ClassVar[str] = "measure"
    over_s: float
    measurements: tuple[MeasureStep, ...]


@dataclass(frozen=True, kw_only=True)
class FaultStep(Step):
    """A fault (:mod:`rig.faults`) from the next cycle for ``duration_s`` [s] (None: until cleared
    or the case ends); ``id`` names it for a ``clear`` step ("" for none)."""

    KIND: ClassVar[str] = "fault"
    id: str
    kind: str
    duration_s: float | None
    params: Mapping[str, Any]
    fault: Fault


@dataclass(frozen=True, kw_only=True)
class ClearStep(Step):
    KIND: ClassVar[str] = "clear"
    id: str


@dataclass(frozen=True, kw_only=True)
class SuspendStep(Step):
    """``steps`` run with the named constraints (all when none are named) not checked."""

    KIND: ClassVar[str] = "suspend"
    constraints: tuple[str, ...]
    steps: tuple[Step, ...]


@dataclass(frozen=True, kw_only=True)
class CallStep(Step):
    """The ``steps`` of another sequence file on the same rig, run inline with ``args`` as its parameters."""

    KIND: ClassVar[str] = "call"
    sequence: Path
    args: Mapping[str, Any]
    steps: tuple[Step, ...]


@dataclass(frozen=True)
class Stimulus:
    """A stimulus CSV: ``times_ns`` [ns] strictly increasing, each column's values at those times."""

    path: Path
    times_ns: tuple[int, ...]
    columns: Mapping[str, tuple[float, ...]]

    @property
    def duration_ns(self) -> int:
        return self.times_ns[-1] - self.times_ns[0]


@dataclass(frozen=True, kw_only=True)
class PlayStep(Step):
    """Each target follows its column of ``stimulus`` (linear between rows) from its first to its
    last time; node inputs are released and signals sent by their node again at the end."""

    KIND: ClassVar[str] = "play"
    stimulus: Stimulus
    targets: Mapping[str, Target]  # column -> target


@dataclass(frozen=True)
class Precondition:
    condition: Condition
    timeout_s: float


@dataclass(frozen=True)
class Constraint:
    name: str
    condition: Condition


@dataclass(frozen=True)
class NodeParams:
    """Parameter overrides of one node, as written at ``pos``."""

    node: str
    values: Mapping[str, Any]
    pos: SourcePos


@dataclass(frozen=True)
class CaseBody:
    """What a case runs, parameters substituted."""

    params: tuple[NodeParams, ...] = ()
    preconditions: tuple[Precondition, ...] = ()
    constraints: tuple[Constraint, ...] = ()
    setup: tuple[Step, ...] = ()
    steps: tuple[Step, ...] = ()
    teardown: tuple[Step, ...] = ()

    def all_steps(self) -> Iterator[Step]:
        """Every step, those inside blocks too, in file order."""
        yield from _walk((*self.setup, *self.steps, *self.teardown))

    def conditions(self) -> Iterator[Condition]:
        """Every expression the case evaluates."""
        for p in self.preconditions:
            yield p.condition
        for c in self.constraints:
            yield c.condition
        for s in self.all_steps():
            if isinstance(s, WaitUntilStep | HoldStep):
                yield s.condition
            elif isinstance(s, MeasureStep):
                yield from s.inputs.values()
            elif isinstance(s, MeasureAllStep):
                for one in s.measurements:
                    yield from one.inputs.values()

    def targets(self) -> Iterator[Target]:
        for s in self.all_steps():
            if isinstance(s, SetStep | RampStep | ReleaseStep):
                yield s.target
            elif isinstance(s, PlayStep):
                yield from s.targets.values()


def _walk(steps: Sequence[Step]) -> Iterator[Step]:
    for s in steps:
        yield s
        if isinstance(s, SuspendStep | CallStep):
            yield from _walk(s.steps)


@dataclass(frozen=True)
class SequenceFile:
    """A loaded sequence file (see the module docstring); ``text`` is the file as read."""

    path: Path
    name: str
    rig: Path
    roles: tuple[str, ...] | None
    params: Mapping[str, Mapping[str, Any]]
    tags: tuple[str, ...]
    parameters: Mapping[str, tuple[Any, ...]]
    text: str
    description: str = ""
    bodies: tuple[CaseBody, ...] = field(default=(), repr=False)
    """One body per point of the grid, in :func:`expand`'s order."""
    _doc: _Y | None = field(default=None, repr=False, compare=False)

    def points(self) -> list[dict[str, Any]]:
        """Every point of the parameter grid (keys in file order; one empty point without a grid)."""
        names = list(self.parameters)
        return [dict(zip(names, values, strict=True))
                for values in itertools.product(*(self.parameters[n] for n in names))]


@dataclass(frozen=True)
class CasePlan:
    """One case of a sequence: a point of its grid, with the body to run."""

    id: str
    name: str
    params: Mapping[str, Any]
    tags: tuple[str, ...]
    sequence: SequenceFile
    body: CaseBody


@dataclass(frozen=True)
class CaseResult:
    """What :func:`run_case` gives: the record, the MCAP log written (if any), and the series of
    every signal the case names, for the report."""

    record: CaseRecord
    log_path: Path | None
    series: Mapping[str, SeriesData]


# ------------------------------------------------------------------------------------ the loader
class _Loader:
    """Loads a sequence file and the files it calls and plays (each read once)."""

    def __init__(self) -> None:
        self.callees: dict[Path, SequenceFile] = {}
        self.stimuli: dict[tuple[Path, str, tuple[str, ...]], Stimulus] = {}

    def load(self, path: Path, stack: tuple[Path, ...], *, top: bool) -> SequenceFile:
        doc, text = _read_yaml(path)
        p = _Parser(self, path, {}, stack)
        top_map = p.mapping(doc, "a sequence file", _TOP_KEYS, ("rig",))
        stem = path.name[: -len(SUFFIX)] if path.name.endswith(SUFFIX) else path.stem
        name = p.text(top_map["name"], "name") if "name" in top_map else stem
        rig_y = top_map["rig"]
        rig_text = p.text(rig_y, "rig")
        rig = (path.parent / rig_text) if not Path(rig_text).is_absolute() else Path(rig_text)
        if not rig.is_file():
            raise SequenceError(rig_y.pos, f'rig config "{rig_text}" not found (looked for {rig}).')
        config = load_config(rig)
        roles: tuple[str, ...] | None = None
        if "roles" in top_map:
            roles = tuple(p.text(r, "roles") for r in p.items(top_map["roles"], "roles"))
            for r, ry in zip(roles, top_map["roles"].value, strict=True):
                if r not in config.roles:
                    raise SequenceError(ry.pos, f'unknown role "{r}" (roles of {rig_text}: {", ".join(config.roles)}).')
        params: dict[str, dict[str, Any]] = {}
        if "params" in top_map:
            for node, ny in p.mapping(top_map["params"], "params").items():
                if node not in config.nodes:
                    raise SequenceError(top_map["params"].keys[node], f'params: unknown node "{node}" '
                                                                      f'(nodes of {rig_text}: {", ".join(config.nodes)}).')
                nc = config.nodes[node]
                if isinstance(nc.params, str | Path):
                    raise SequenceError(top_map["params"].keys[node], f'params: node "{node}" reads its parameters '
                                                                      f"from {nc.params}; only a node with params "
                                                                      "given as a mapping (or none) takes overrides.")
                params[node] = _plain(_Y(p.mapping(ny, f"params.{node}"), ny.pos))
        tags = tuple(p.text(t, "tags") for t in p.items(top_map["tags"], "tags")) if "tags" in top_map else ()
        description = p.text(top_map["description"], "description") if "description" in top_map else ""
        parameters: dict[str, tuple[Any, ...]] = {}
        if "parameters" in top_map:
            grid = top_map["parameters"]
            for key, vy in p.mapping(grid, "parameters").items():
                if not _NAME.fullmatch(key):
                    raise SequenceError(grid.keys[key], f'parameters: expected a name (letters, digits, _), but got "{key}".')
                parameters[key] = self._values(key, vy)
            size = math.prod(len(v) for v in parameters.values())
            if size > MAX_CASES:
                raise SequenceError(grid.pos, f"parameters: expected at most {MAX_CASES} cases, but the grid has {size}.")
        seq = SequenceFile(path, name, rig, roles, params, tags, parameters, text, description, (), doc)
        bodies = tuple(self.body(seq, point, (*stack, path.resolve()), top=top) for point in seq.points())
        return replace(seq, bodies=bodies)

    @staticmethod
    def _values(key: str, vy: _Y) -> tuple[Any, ...]:
        items = vy.value if isinstance(vy.value, list) else None
        if not items:
            raise SequenceError(vy.pos, f'parameters.{key}: expected a list of values (numbers or strings), but got '
                                        f"{_show(vy)}.")
        values: list[Any] = []
        seen: dict[str, SourcePos] = {}
        for item in items:
            v = item.value
            if isinstance(v, bool) or not isinstance(v, int | float | str) or (isinstance(v, str) and not v):
                raise SequenceError(item.pos, f"parameters.{key}: expected a number or a string, but got {_show(v)}.")
            text = _fmt(v)
            if text in seen:
                raise SequenceError(item.pos, f'parameters.{key}: value {text} twice (first at line {seen[text].line}).')
            seen[text] = item.pos
            values.append(v)
        return tuple(values)

    def body(self, seq: SequenceFile, point: Mapping[str, Any], stack: tuple[Path, ...], *, top: bool) -> CaseBody:
        """The case of ``seq`` at ``point``: its parts parsed with the parameters substituted."""
        assert seq._doc is not None
        doc = seq._doc.value
        p = _Parser(self, seq.path, point, stack, rig=seq.rig)
        node_params = tuple(
            NodeParams(node, {k: p.substituted(v) for k, v in doc["params"].value[node].value.items()},
                       doc["params"].keys[node])
            for node in seq.params
        )
        body = CaseBody(
            node_params,
            tuple(p.precondition(y) for y in p.items(doc["preconditions"], "preconditions")) if "preconditions" in doc else (),
            tuple(p.constraint(y) for y in p.items(doc["constraints"], "constraints")) if "constraints" in doc else (),
            p.steps(doc["setup"], "setup") if "setup" in doc else (),
            p.steps(doc["steps"], "steps") if "steps" in doc else (),
            p.steps(doc["teardown"], "teardown") if "teardown" in doc else (),
        )
        names: dict[str, SourcePos] = {}
        for c in body.constraints:
            if c.name in names:
                raise SequenceError(c.condition.pos, f'constraint "{c.name}" twice (first at line {names[c.name].line}).')
            names[c.name] = c.condition.pos
        p.check_clears((*body.setup, *body.steps, *body.teardown))
        if top:
            for s in body.all_steps():
                if isinstance(s, SuspendStep):
                    for n in s.constraints:
                        if n not in names:
                            raise SequenceError(s.pos, f'suspend: unknown constraint "{n}" (constraints: '
                                                       f'{", ".join(names) or "none"}).')
        return body

    def callee(self, path: Path, pos: SourcePos, stack: tuple[Path, ...]) -> SequenceFile:
        key = path.resolve()
        if key in stack:
            chain = " -> ".join(s.name for s in (*stack[stack.index(key):], key))
            raise SequenceError(pos, f"call: a sequence may not call itself ({chain}).")
        if key not in self.callees:
            self.callees[key] = self.load(path, stack, top=False)
        return self.callees[key]

    def stimulus(self, path: Path, pos: SourcePos, time: str, columns: tuple[str, ...]) -> Stimulus:
        key = (path.resolve(), time, columns)
        if key not in self.stimuli:
            self.stimuli[key] = _read_stimulus(path, pos, time, columns)
        return self.stimuli[key]


def _read_stimulus(path: Path, pos: SourcePos, time: str, columns: tuple[str, ...]) -> Stimulus:
    file = str(path)
    try:
        with path.open("rb") as f:
            data = f.read(MAX_CSV_BYTES + 1)
    except OSError as exc:
        raise SequenceError(pos, f'play: cannot read stimulus file "{path}": {exc.strerror or exc}.') from None
    if len(data) > MAX_CSV_BYTES:
        raise SequenceError(pos, f'play: expected a stimulus file of at most {MAX_CSV_BYTES} bytes: "{path}".')
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise SequenceError(SourcePos(file, line, 1), "expected a CSV file in UTF-8.") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise SequenceError(SourcePos(file, 1, 1), "expected a header row naming the columns, but the file is empty.")
    header = [h.strip() for h in rows[0]]
    for name in (time, *columns):
        if name not in header:
            raise SequenceError(pos, f'play: no column "{name}" in {path.name} (columns: {", ".join(header)}).')
    index = {name: header.index(name) for name in (time, *columns)}
    times: list[int] = []
    values: dict[str, list[float]] = {c: [] for c in columns}
    if len(rows) > MAX_CSV_ROWS + 1:
        raise SequenceError(SourcePos(file, 1, 1), f"expected at most {MAX_CSV_ROWS} rows, but got {len(rows) - 1}.")
    for line, row in enumerate(rows[1:], 2):
        if not any(cell.strip() for cell in row):
            continue

        def cell(name: str, row: list[str] = row, line: int = line) -> float:
            i = index[name]
            col = sum(len(c) + 1 for c in row[:i]) + 1
            text = row[i].strip() if i < len(row) else ""
            try:
                v = float(text)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise SequenceError(SourcePos(file, line, col), f'column "{name}": expected a finite number, '
                                                                f"but got {text!r}.") from None
            return v

        t_s = cell(time)
        t_ns = round(t_s * 1e9)
        if not 0 <= t_s <= MAX_TIME_S or (times and t_ns <= times[-1]):
            raise SequenceError(SourcePos(file, line, 1), f'column "{time}": expected times from 0 to {MAX_TIME_S:g} s '
                                                          f"increasing from row to row, but got {t_s:g}.")
        times.append(t_ns)
        for c in columns:
            values[c].append(cell(c))
    if len(times) < 2:
        raise SequenceError(SourcePos(file, 1, 1), f"expected at least 2 rows of values, but got {len(times)}.")
    return Stimulus(path, tuple(times), {c: tuple(v) for c, v in values.items()})


class _Parser:
    """Reads the parts of one file for one point of its grid (every string substituted)."""

    def __init__(self, loader: _Loader, path: Path, params: Mapping[str, Any], stack: tuple[Path, ...],
                 *, rig: Path | None = None) -> None:
        self.loader = loader
        self.path = path
        self.params = params
        self.stack = stack
        self.rig = rig

    # -------------------------------------------------------------- values
    def value(self, y: _Y) -> Any:
        """A scalar with the parameters substituted (mappings and lists as they are)."""
        if isinstance(y.value, str):
            return _substitute(y.value, y.pos, self.params)[0]
        if isinstance(y.value, dict | list):
            return _plain(y)
        return y.value

    def substituted(self, y: _Y) -> Any:
        """The plain value of ``y`` with the parameters substituted in every string at any depth
        (e.g. a profile's ``points: [[35, "{grade_deg}"]]`` in ``params``)."""
        if isinstance(y.value, dict):
            return {k: self.substituted(v) for k, v in y.value.items()}
        if isinstance(y.value, list):
            return [self.substituted(v) for v in y.value]
        return self.value(y)

    def text(self, y: _Y, what: str) -> str:
        v = self.value(y)
        if not isinstance(v, str) or not v.strip():
            raise SequenceError(y.pos, f"{what}: expected a non-empty string, but got {_show(v)}.")
        return v

    def number(self, y: _Y, what: str, *, low: float | None = None, above: float | None = None) -> float:
        v = self.value(y)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise SequenceError(y.pos, f"{what}: expected a number, but got {_show(v)}.")
        if low is not None and v < low:
            raise SequenceError(y.pos, f"{what}: expected a number greater than or equal to {low:g}, but got {v:g}.")
        if above is not None and v <= above:
            raise SequenceError(y.pos, f"{what}: expected a number greater than {above:g}, but got {v:g}.")
        if abs(v) > MAX_TIME_S and what.endswith("_s"):
            raise SequenceError(y.pos, f"{what}: expected at most {MAX_TIME_S:g} s, but got {v:g}.")
        return float(v)

    def flag(self, y: _Y, what: str) -> bool:
        v = self.value(y)
        if not isinstance(v, bool):
            raise SequenceError(y.pos, f"{what}: expected true or false, but got {_show(v)}.")
        return v

    def items(self, y: _Y, what: str) -> list[_Y]:
        if not isinstance(y.value, list):
            raise SequenceError(y.pos, f"{what}: expected a list, but got {_show(y)}.")
        return list(y.value)

    def mapping(self, y: _Y, what: str, allowed: Sequence[str] | None = None,
                required: Sequence[str] = ()) -> dict[str, _Y]:
        if not isinstance(y.value, dict):
            keys = f" with keys {', '.join(allowed)}" if allowed else ""
            raise SequenceError(y.pos, f"{what}: expected a mapping{keys}, but got {_show(y)}.")
        if allowed is not None:
            for key in y.value:
                if key not in allowed:
                    raise SequenceError(y.keys[key], f'{what}: unknown key "{key}" (allowed: {", ".join(allowed)}).')
        for key in required:
            if key not in y.value:
                raise SequenceError(y.pos, f'{what}: missing key "{key}".')
        return dict(y.value)

    def condition(self, y: _Y, what: str) -> Condition:
        raw = y.value
        if isinstance(raw, int | float) and not isinstance(raw, bool):
            raw = _fmt(raw)
        if not isinstance(raw, str):
            raise SequenceError(y.pos, f"{what}: expected an expression (a string), but got {_show(y)}.")
        text, segments = _substitute(raw, y.pos, self.params)
        text = _fmt(text) if not isinstance(text, str) else text
        try:
            expr = parse_expr(text, y.pos)
        except SequenceError as err:
            raise _place(err, y.pos, segments) from None
        return Condition(text, y.pos, expr, segments)

    def target(self, y: _Y, what: str) -> Target:
        return Target(self.text(y, what), y.pos)

    # -------------------------------------------------------------- parts
    def precondition(self, y: _Y) -> Precondition:
        m = self.mapping(y, "precondition", ("condition", "timeout_s"), ("condition",))
        timeout = self.number(m["timeout_s"], "precondition timeout_s", low=0) if "timeout_s" in m else 0.0
        return Precondition(self.condition(m["condition"], "precondition condition"), timeout)

    def constraint(self, y: _Y) -> Constraint:
        m = self.mapping(y, "constraint", ("name", "condition"), ("condition",))
        cond = self.condition(m["condition"], "constraint condition")
        return Constraint(self.text(m["name"], "constraint name") if "name" in m else cond.text, cond)

    def steps(self, y: _Y, what: str) -> tuple[Step, ...]:
        return tuple(self.step(s) for s in self.items(y, what))

    def step(self, y: _Y) -> Step:
        m = self.mapping(y, "step")
        kinds = [k for k in m if k in STEP_KINDS]
        for key in m:
            if key not in STEP_KINDS and key not in STEP_OPTIONS:
                if kinds:
                    raise SequenceError(y.keys[key], f'{kinds[0]} step: unknown key "{key}" (allowed: '
                                                     f'{", ".join(STEP_OPTIONS)} beside the step kind).')
                raise SequenceError(y.keys[key], f'unknown step kind "{key}" (known: {", ".join(STEP_KINDS)}).')
        if not kinds:
            raise SequenceError(y.pos, f'a step needs one key naming its kind (known: {", ".join(STEP_KINDS)}).')
        if len(kinds) > 1:
            raise SequenceError(y.keys[kinds[1]], f'a step has one kind, but got "{kinds[0]}" and "{kinds[1]}".')
        kind = kinds[0]
        common: dict[str, Any] = {"pos": y.keys[kind]}
        if "name" in m:
            common["label"] = self.text(m["name"], f"{kind} step name")
        if "continue_on_fail" in m:
            common["continue_on_fail"] = self.flag(m["continue_on_fail"], f"{kind} continue_on_fail")
        if "retry" in m:
            r = self.value(m["retry"])
            if isinstance(r, bool) or not isinstance(r, int) or not 0 <= r <= MAX_RETRY:
                raise SequenceError(m["retry"].pos, f"{kind} retry: expected a whole number from 0 to {MAX_RETRY}, "
                                                    f"but got {_show(r)}.")
            common["retry"] = r
        parse: Callable[[_Y, dict[str, Any]], Step] = getattr(self, f"_{kind}")
        return parse(m[kind], common)

    def _set(self, y: _Y, common: dict[str, Any]) -> Step:
        m = self.mapping(y, "set", ("target", "value"), ("target", "value"))
        v = self.value(m["value"])
        if isinstance(v, bool) or not isinstance(v, int | float | str) or (isinstance(v, float) and not math.isfinite(v)):
            raise SequenceError(m["value"].pos, f"set value: expected a number or a choice name, but got {_show(v)}.")
        return SetStep(target=self.target(m["target"], "set target"), value=v if isinstance(v, str) else float(v),
                       **common)

    def _ramp(self, y: _Y, common: dict[str, Any]) -> Step:
        m = self.mapping(y, "ramp", ("target", "to", "over_s"), ("target", "to", "over_s"))
        return RampStep(target=self.target(m["target"], "ramp target"), to=self.number(m["to"], "ramp to"),
                        over_s=self.number(m["over_s"], "ramp over_s", above=0), **common)

    def _release(self, y: _Y, common: dict[str, Any]) -> Step:
        return ReleaseStep(target=self.target(y, "release"), **common)

    def _wait(self, y: _Y, common: dict[str, Any]) -> Step:
        return WaitStep(seconds=self.number(y, "wait (seconds)", low=0), **common)

    def _wait_until(self, y: _Y, common: dict[str, Any]) -> Step:
        m = self.mapping(y, "wait_until", ("condition", "timeout_s"), ("condition", "timeout_s"))
        return WaitUntilStep(condition=self.condition(m["condition"], "wait_until condition"),
                             timeout_s=self.number(m["timeout_s"], "wait_until timeout_s", low=0), **common)

    def _hold(self, y: _Y, common: dict[str, Any]) -> Step:
        m = self.mapping(y, "hold", ("condition", "duration_s"), ("condition", "duration_s"))
        return HoldStep(condition=self.condition(m["condition"], "hold condition"),
                        duration_s=self.number(m["duration_s"], "hold duration_s", low=0), **common)

    def _log(self, y: _Y, common: dict[str, Any]) -> Step:
        return LogStep(text=self.text(y, "log"), **common)

    def _measure(self, y: _Y, common: dict[str, Any]) -> Step:
        if isinstance(y.value, dict) and "measurements" in y.value:
            m = self.mapping(y, "measure", ("over_s", "measurements"), ("over_s", "measurements"))
            over_s = self.number(m["over_s"], "measure over_s", low=0)
            if over_s <= 0:
                raise SequenceError(m["over_s"].pos, f"measure over_s: expected a value greater than 0, but got {over_s:g}.")
            items = m["measurements"]
            if not isinstance(items.value, list) or not items.value:
                raise SequenceError(items.pos, f"measure measurements: expected a list of measurements, but got {_show(items)}.")
            parts = []
            for item in items.value:
                one = self._measure(item, {**common, "pos": item.pos})
                assert isinstance(one, MeasureStep)
                if "over_s" in (item.value if isinstance(item.value, dict) else {}):
                    raise SequenceError(item.keys["over_s"], 'measure: "over_s" is the window of all measurements: give it once, above.')
                parts.append(one)
            names = [p_.name for p_ in parts]
            dup = next((n for n in names if names.count(n) > 1), None)
            if dup is not None:
                raise SequenceError(items.pos, f'measure measurements: the name "{dup}" is given twice.')
            return MeasureAllStep(over_s=over_s, measurements=tuple(parts), **common)
        base = ("name", "kind", "over_s", "unit", "low", "high", "equals", "tolerance", "doc")
        m = self.mapping(y, "measure", None, ("name", "kind"))
        name = self.text(m["name"], "measure name")
        kind = self.text(m["kind"], f'measure "{name}" kind')
        cls = KINDS.get(kind)
        if cls is None:
            raise SequenceError(m["kind"].pos, f'measure "{name}": unknown kind "{kind}" (known: {", ".join(KINDS)}).')
        accepted = [n for n, p in inspect.signature(cls.__init__).parameters.items()
                    if p.kind is inspect.Parameter.KEYWORD_ONLY and n != "pos"]
        what = f'measure "{name}"'
        self.mapping(y, what, (*base, *cls.inputs, *accepted), (*cls.inputs,))
        pos = common["pos"]

        def opt(key: str) -> float | None:
            return self.number(m[key], f"{what} {key}") if key in m else None

        unit = self.value(m["unit"]) if "unit" in m else ""
        doc = self.value(m["doc"]) if "doc" in m else ""
        if not isinstance(unit, str) or not isinstance(doc, str):
            bad = "unit" if not isinstance(unit, str) else "doc"
            raise SequenceError(m[bad].pos, f"{what} {bad}: expected a string, but got {_show(m[bad])}.")
        limits = Limits(opt("low"), opt("high"), opt("equals"), opt("tolerance") or 0.0, pos=pos)
        spec = MeasurementSpec(name, kind, unit, limits, doc, pos=pos)
        params = {k: self.value(m[k]) for k in accepted if k in m}
        create(kind, params, pos)  # checks the kind's parameters
        inputs = {i: self.condition(m[i], f"{what} {i}") for i in cls.inputs}
        over_s = self.number(m["over_s"], f"{what} over_s", low=0) if "over_s" in m else 0.0
        return MeasureStep(name=name, kind=kind, over_s=over_s, unit=spec.unit, limits=limits, doc=doc,
                           inputs=inputs, params=params, **common)

    def _fault(self, y: _Y, common: dict[str, Any]) -> Step:
        m = self.mapping(y, "fault", None, ("kind",))
        kind = self.text(m["kind"], "fault kind")
        fid = self.text(m["id"], "fault id") if "id" in m else ""
        duration = self.number(m["duration_s"], "fault duration_s", above=0) if "duration_s" in m else None
        params = {k: self.value(v) for k, v in m.items() if k not in ("id", "kind", "duration_s")}
        try:
            fault = make_fault(kind, params, "fault")
        except ConfigError as exc:
            text = str(exc)
            key = "kind" if "unknown fault kind" in text else next(
                (k for k in params if f'"{k}"' in text or f"fault.{k}:" in text), None)
            raise SequenceError(y.keys[key] if key else common["pos"], text) from None
        return FaultStep(id=fid, kind=kind, duration_s=duration, params=params, fault=fault, **common)

    def _clear(self, y: _Y, common: dict[str, Any]) -> Step:
        return ClearStep(id=self.text(y, "clear (a fault id)"), **common)

    def _suspend(self, y: _Y, common: dict[str, Any]) -> Step:
        m = self.mapping(y, "suspend", ("constraints", "steps"), ("steps",))
        names = tuple(self.text(n, "suspend constraints") for n in self.items(m["constraints"], "suspend constraints")) \
            if "constraints" in m else ()
        return SuspendStep(constraints=names, steps=self.steps(m["steps"], "suspend steps"), **common)

    def _call(self, y: _Y, common: dict[str, Any]) -> Step:
        m = self.mapping(y, "call", ("sequence", "args"), ("sequence",))
        rel = self.text(m["sequence"], "call sequence")
        path = self.path.parent / rel
        if not path.is_file():
            raise SequenceError(m["sequence"].pos, f'call: sequence file "{rel}" not found (looked for {path}).')
        callee = self.loader.callee(path, m["sequence"].pos, self.stack)
        if self.rig is not None and callee.rig.resolve() != self.rig.resolve():
            raise SequenceError(m["sequence"].pos, f'call: "{rel}" runs on rig {callee.rig}, not on {self.rig}.')
        args: dict[str, Any] = {}
        if "args" in m:
            argmap = self.mapping(m["args"], "call args")
            for key, ay in argmap.items():
                if key not in callee.parameters:
                    raise SequenceError(m["args"].keys[key], f'call args: "{rel}" has no parameter "{key}" '
                                                             f'(parameters: {", ".join(callee.parameters) or "none"}).')
                v = self.value(ay)
                if isinstance(v, bool) or not isinstance(v, int | float | str):
                    raise SequenceError(ay.pos, f"call args {key}: expected a number or a string, but got {_show(v)}.")
                args[key] = v
        missing = [k for k in callee.parameters if k not in args]
        if missing:
            raise SequenceError(m["sequence"].pos, f'call: "{rel}" needs its parameter "{missing[0]}" in args.')
        ordered = {k: args[k] for k in callee.parameters}
        assert callee._doc is not None
        doc = callee._doc.value
        sub = _Parser(self.loader, callee.path, ordered, (*self.stack, callee.path.resolve()), rig=callee.rig)
        steps = sub.steps(doc["steps"], "steps") if "steps" in doc else ()
        sub.check_clears(steps)
        return CallStep(sequence=callee.path, args=ordered, steps=steps, **common)

    def _play(self, y: _Y, common: dict[str, Any]) -> Step:
        m = self.mapping(y, "play", ("file", "time", "targets"), ("file", "time", "targets"))
        rel = self.text(m["file"], "play file")
        path = self.path.parent / rel
        if not path.is_file():
            raise SequenceError(m["file"].pos, f'play: stimulus file "{rel}" not found (looked for {path}).')
        time = self.text(m["time"], "play time")
        tmap = self.mapping(m["targets"], "play targets")
        if not tmap:
            raise SequenceError(m["targets"].pos, "play targets: expected at least one column: target.")
        targets = {col: self.target(ty, f"play targets.{col}") for col, ty in tmap.items()}
        stimulus = self.loader.stimulus(path, m["file"].pos, time, tuple(targets))
        return PlayStep(stimulus=stimulus, targets=targets, **common)

    def check_clears(self, steps: Sequence[Step]) -> None:
        """Every ``clear`` names a fault ``id`` of these steps (a called file's steps: its own)."""
        ids = set()
        todo = list(steps)
        while todo:
            s = todo.pop()
            if isinstance(s, FaultStep) and s.id:
                ids.add(s.id)
            elif isinstance(s, SuspendStep):
                todo.extend(s.steps)
        todo = list(steps)
        while todo:
            s = todo.pop()
            if isinstance(s, ClearStep) and s.id not in ids:
                raise SequenceError(s.pos, f'clear: no fault with id "{s.id}" (ids: {", ".join(sorted(ids)) or "none"}).')
            if isinstance(s, SuspendStep):
                todo.extend(s.steps)


def load_sequence(path: str | Path) -> SequenceFile:
    """Read and check a sequence file, the files it calls and plays, for every point of its grid;
    :class:`SequenceError` (one line ``file:line:col: ...``) on anything malformed."""
    p = Path(path)
    return _Loader().load(p, (), top=True)


def expand(seq: SequenceFile) -> list[CasePlan]:
    """Every case of ``seq``: one per point of its grid, id ``name[key=value,...]`` (keys in file order)."""
    plans = []
    for point, body in zip(seq.points(), seq.bodies, strict=True):
        case_id = seq.name if not point else f"{seq.name}[{','.join(f'{k}={_fmt(v)}' for k, v in point.items())}]"
        plans.append(CasePlan(case_id, seq.name, point, seq.tags, seq, body))
    return plans


def find_sequences(paths: Sequence[str | Path]) -> list[Path]:
    """The sequence files named: files as given, directories searched for ``*.seq.yaml``; sorted."""
    found: set[Path] = set()
    for item in paths:
        p = Path(item)
        if p.is_dir():
            found.update(f for f in p.rglob(f"*{SUFFIX}") if f.is_file())
        elif p.is_file():
            found.add(p)
        else:
            raise SequenceError(SourcePos(str(p)), "no such sequence file or directory.")
    return sorted(found)


# ------------------------------------------------------------------------------------- the runner
@dataclass(frozen=True)
class _Play(Fault):
    """A signal following a stimulus column (linear between rows), from schedule time ``t0_ns``."""

    KIND: ClassVar[str] = "play"
    SIGNAL: ClassVar[bool] = True
    signal: str = ""
    source: str = ""
    times_ns: tuple[int, ...] = field(default=(), repr=False)
    values: tuple[float, ...] = field(default=(), repr=False)
    t0_ns: int = 0

    def describe(self) -> str:
        return f'play {self.signal} from {self.source} on "{self.message}"'

    def override(self, value: float, state: dict[str, Any], t_ns: int) -> float:
        return _interpolate(self.times_ns, self.values, self.times_ns[0] + t_ns - self.t0_ns)


def _interpolate(times_ns: Sequence[int], values: Sequence[float], t_ns: int) -> float:
    i = bisect.bisect_right(times_ns, t_ns)
    if i == 0:
        return values[0]
    if i >= len(times_ns):
        return values[-1]
    t0, t1 = times_ns[i - 1], times_ns[i]
    return values[i - 1] + (values[i] - values[i - 1]) * (t_ns - t0) / (t1 - t0)


def _resolve(rig: Rig) -> Callable[[str], Callable[[], float]]:
    def resolve(name: str) -> Callable[[], float]:
        if name.startswith("stats."):
            if name[len("stats."):] not in STATS_NAMES:
                raise KeyError(f'unknown counter (counters: {", ".join("stats." + s for s in STATS_NAMES)})')
            return lambda: 0.0
        return value_getter(rig, name)

    return resolve


class _Binding:
    """Checks a case against a built rig before its first cycle: every expression, target and fault."""

    def __init__(self, rig: Rig) -> None:
        self.rig = rig
        self.resolve = _resolve(rig)

    def check(self, body: CaseBody) -> None:
        for cond in body.conditions():
            try:
                cond.expr.bind(self.resolve, lambda n: signal_choices(self.rig, n), self.rig.plan.period_ns)
            except SequenceError as err:
                raise cond.place(err) from None
        for s in body.all_steps():
            if isinstance(s, SetStep):
                self.target(s.target, (s.value,), s.KIND)
            elif isinstance(s, RampStep):
                self.target(s.target, (s.to,), s.KIND, ramp_s=s.over_s)
            elif isinstance(s, ReleaseStep):
                self.target(s.target, (), s.KIND)
            elif isinstance(s, PlayStep):
                for col, t in s.targets.items():
                    column = s.stimulus.columns[col]
                    self.target(t, (min(column), max(column)), s.KIND)
            elif isinstance(s, FaultStep):
                self.fault(s.fault, s.pos)

    def fault(self, fault: Fault, pos: SourcePos) -> None:
        try:
            check_fault(self.rig.plan, fault, "fault")
        except ConfigError as exc:
            raise SequenceError(pos, str(exc)) from None

    def node_input(self, target: Target) -> tuple[str, str] | None:
        name = target.text.removeprefix("node:")
        node, _, port = name.partition(".")
        if node not in self.rig.nodes:
            if target.text.startswith("node:"):
                raise SequenceError(target.pos, f'unknown node "{node}" (nodes run here: {", ".join(self.rig.nodes)}).')
            return None
        np_ = self.rig.plan.node(node)
        inputs = np_.model_class.declared_ports(np_.params)[0]
        if port not in inputs:
            raise SequenceError(target.pos, f'node "{node}" has no input "{port}" (inputs: {", ".join(inputs)}).')
        return node, port

    def target(self, target: Target, values: tuple[float | str, ...], kind: str, *, ramp_s: float = 0.0) -> None:
        node_port = self.node_input(target)
        if node_port is not None:
            node, port = node_port
            binding = next((i for i in self.rig.plan.node(node).inputs if i.port == port), None)
            for v in values:
                if isinstance(v, str):
                    raise SequenceError(target.pos, f'{kind} "{target.text}": a node input takes a number, but got "{v}".')
                if binding is not None and not binding.ref.is_status:
                    lo, hi = signal_range(self.rig.plan.db_messages[binding.ref.message], binding.ref.signal)
                    if not lo <= v <= hi:
                        raise SequenceError(target.pos, f'{kind} "{target.text}": expected a value from {lo:g} to {hi:g} '
                                                        f'(signal "{binding.ref}"), but got {v:g}.')
            return
        message, _, signal = target.text.partition(".")
        dbm = self.rig.plan.db_messages.get(message)
        if dbm is None or not signal:
            raise SequenceError(target.pos, f'{kind}: "{target.text}" is no node input (nodes run here: '
                                            f'{", ".join(self.rig.nodes)}) and no Message.Signal of the DBCs.')
        if not any(s.name == signal for s in dbm.signals):
            raise SequenceError(target.pos, f'{kind}: unknown signal "{signal}" in message "{message}" '
                                            f'(signals: {", ".join(s.name for s in dbm.signals)}).')
        for v in values:
            if isinstance(v, str):
                table = signal_choices(self.rig, target.text) or {}
                if v not in table:
                    raise SequenceError(target.pos, f'{kind} "{target.text}": unknown value "{v}" '
                                                    f'(values: {", ".join(table) or "none: a number"}).')
                v = table[v]
            fault: Fault = (Ramp(message=message, signal=signal, to=v, over_s=ramp_s) if ramp_s
                            else SetValue(message=message, signal=signal, value=v))
            try:
                check_fault(self.rig.plan, fault, kind)
            except ConfigError as exc:
                raise SequenceError(target.pos, str(exc)) from None


class _Series:
    """The values of the named signals at every cycle (decimated to keep at most
    :data:`MAX_SERIES_POINTS` per signal)."""

    def __init__(self, rig: Rig, names: Sequence[str]) -> None:
        self.names = list(names)
        resolve = _resolve(rig)
        self.getters = [resolve(n) for n in self.names]
        self.units = [_unit(rig, n) for n in self.names]
        self.t_s: list[float] = []
        self.values: list[list[float]] = [[] for _ in self.names]
        self.stride = 1
        self.count = 0

    def on_cycle(self, view: RigView) -> None:
        self.count += 1
        if (self.count - 1) % self.stride:
            return
        self.t_s.append(view.t_ns / 1e9)
        for values, get in zip(self.values, self.getters, strict=True):
            values.append(get())
        if len(self.t_s) >= MAX_SERIES_POINTS:
            self.t_s = self.t_s[::2]
            self.values = [v[::2] for v in self.values]
            self.stride *= 2

    def data(self) -> dict[str, SeriesData]:
        return {n: SeriesData(list(self.t_s), v, u) for n, v, u in zip(self.names, self.values, self.units, strict=True)}


def _unit(rig: Rig, name: str) -> str:
    owner, _, item = name.removeprefix("node:").partition(".")
    dbm = rig.plan.db_messages.get(owner)
    if dbm is not None and owner in rig.view.messages:
        sig = next((s for s in dbm.signals if s.name == item), None)
        return str(sig.unit or "") if sig is not None else ""
    try:
        return rig.plan.node(owner).ports[item].unit
    except (ConfigError, KeyError):
        return ""


class _Runner:
    """Runs a case body on a :class:`Case` (see the module docstring for the order and the rules)."""

    def __init__(self, case: Case, body: CaseBody) -> None:
        self.case = case
        self.rig = case.rig
        self.body = body
        self.faults: dict[str, FaultHandle] = {}

    def run(self) -> None:
        case = self.case
        try:
            if self.steps(self.body.setup, 1):
                for p in self.body.preconditions:
                    case.precondition(p.condition.text, p.timeout_s, pos=p.condition.pos)
                for c in self.body.constraints:
                    case.constrain(c.name, c.condition.text, pos=c.condition.pos)
                self.steps(self.body.steps, 1)
        finally:
            self.teardown()

    def teardown(self) -> None:
        for s in self.body.teardown:
            try:
                self.step(s, 1)
            except Exception:
                continue  # recorded as an ERROR step: the case is ERROR; the other teardown steps run

    def steps(self, steps: Sequence[Step], attempt: int) -> bool:
        """Run ``steps`` in order; False when one failed without ``continue_on_fail`` (the rest not run)."""
        return all(self.step(s, attempt) for s in steps)

    def step(self, s: Step, attempt: int) -> bool:
        """Run ``s`` with its retries; True when the case may go on."""
        for n in range(1, s.retry + 2):
            number = n if s.retry else attempt
            if isinstance(s, SuspendStep | CallStep):
                ok = self.block(s, number)
            else:
                self.case.attempt = number
                first = len(self.case.steps)
                try:
                    self.leaf(s)
                finally:
                    self.case.attempt = 1
                ok = not any(r.verdict in (Verdict.FAIL, Verdict.ERROR) for r in self.case.steps[first:])
            if ok:
                return True
        return s.continue_on_fail

    def block(self, s: SuspendStep | CallStep, attempt: int) -> bool:
        if isinstance(s, SuspendStep):
            with self.case.suspended(*s.constraints):
                return self.steps(s.steps, attempt)
        return self.steps(s.steps, attempt)

    def leaf(self, s: Step) -> None:
        case = self.case
        if s.label:
            with case.step(s.label, s.KIND):
                self.action(s)
        else:
            self.action(s)

    def action(self, s: Step) -> None:
        case = self.case
        if isinstance(s, SetStep):
            case.set(s.target.text, s.value)
        elif isinstance(s, RampStep):
            case.ramp(s.target.text, s.to, s.over_s)
        elif isinstance(s, ReleaseStep):
            case.release(s.target.text)
        elif isinstance(s, WaitStep):
            case.wait(s.seconds)
        elif isinstance(s, WaitUntilStep):
            case.wait_until(s.condition.text, s.timeout_s, pos=s.condition.pos)
        elif isinstance(s, HoldStep):
            case.hold(s.condition.text, s.duration_s, pos=s.condition.pos)
        elif isinstance(s, LogStep):
            case.log(s.text)
        elif isinstance(s, MeasureStep):
            limits = s.limits
            case.measure(s.name, s.kind, over_s=s.over_s, unit=s.unit, low=limits.low, high=limits.high,
                         equals=limits.equals, tolerance=limits.tolerance, doc=s.doc, pos=s.pos,
                         **{k: c.text for k, c in s.inputs.items()}, **s.params)
        elif isinstance(s, MeasureAllStep):
            case.measure_all(s.over_s, [
                {"name": one.name, "kind": one.kind, "unit": one.unit, "low": one.limits.low,
                 "high": one.limits.high, "equals": one.limits.equals, "tolerance": one.limits.tolerance,
                 "doc": one.doc, **{k: c.text for k, c in one.inputs.items()}, **one.params}
                for one in s.measurements], name=s.label, pos=s.pos)
        elif isinstance(s, FaultStep):
            handle = case.fault(s.kind, duration_s=s.duration_s, **s.params)
            if s.id:
                self.faults[s.id] = handle
        elif isinstance(s, ClearStep):
            injected = self.faults.get(s.id)
            if injected is not None:
                case.clear(injected)
            else:
                with case.step(f"clear {s.id}", "clear") as st:
                    st.verdict, st.message = Verdict.SKIPPED, f'fault "{s.id}" was not injected'
        elif isinstance(s, PlayStep):
            self.play(s)
        else:
            raise AssertionError(f"unknown step {s!r}")

    def play(self, s: PlayStep) -> None:
        case, rig, stim = self.case, self.rig, s.stimulus
        with case.step(s.label or f"play {stim.path.name}", "play"):
            t0 = rig.t_ns
            inputs: list[tuple[str, str, tuple[float, ...]]] = []
            handles: list[FaultHandle] = []
            hook = None
            try:
                for col, target in s.targets.items():
                    values = stim.columns[col]
                    name = target.text.removeprefix("node:")
                    node, _, port = name.partition(".")
                    if node in rig.nodes:
                        rig.override_input(node, port, values[0])
                        inputs.append((node, port, values))
                        continue
                    message, _, signal = target.text.partition(".")
                    fault = _Play(message=message, signal=signal, source=stim.path.name, times_ns=stim.times_ns,
                                  values=values, t0_ns=t0)
                    handles.append(rig.inject(fault, where=f"play {stim.path.name}"))
                if inputs:
                    def hook(view: RigView) -> None:
                        t = stim.times_ns[0] + view.t_ns - t0 + view.period_ns  # the nodes' next step
                        for node, port, values in inputs:
                            rig.override_input(node, port, _interpolate(stim.times_ns, values, t))

                    rig.add_hook(hook)
                case.wait(stim.duration_ns / 1e9)
            finally:
                if hook is not None:
                    rig.remove_hook(hook)
                for node, port, _ in inputs:
                    rig.release_input(node, port)
                for h in handles:
                    h.clear()


def _bus(config: RigConfig, bus: str | None, channel: str | None) -> str | Mapping[str, Any] | None:
    """The bus every role uses: ``bus``, with ``channel`` as its channel when it is in-process
    (``local``/``virtual``, the config's bus when ``bus`` is None); a real interface is kept."""
    if channel is None:
        return bus
    spec = parse_bus_spec(bus if bus is not None else config.bus)
    if spec.interface not in ("local", "virtual"):
        return bus
    return str(replace(spec, channel=channel))


def _override_params(config: RigConfig, body: CaseBody) -> dict[str, SourcePos]:
    """Apply the case's node parameter overrides to ``config``; the places they name, by node."""
    origins: dict[str, SourcePos] = {}
    for np_ in body.params:
        nc = config.nodes[np_.node]
        origin = f"{np_.pos}: params.{np_.node}"
        base = dict(nc.params) if isinstance(nc.params, Mapping) else {}
        nc.params = Overrides({**base, **np_.values}, origin)
        origins[np_.node] = np_.pos
    return origins


def run_case(plan: CasePlan, *, roles: Sequence[str] | None = None, bus: str | None = None,
             clock: str | None = None, log_path: Path | bool | None = False, sinks: Sequence[Sink] = (),
             channel: str | None = None) -> CaseResult:
    """Build the rig of ``plan``'s sequence and run the case on it (see the module docstring).

    ``roles`` (default: the sequence's, else all), ``bus``, ``clock`` replace the config's;
    ``channel`` gives an in-process bus its own channel; ``log_path``: True for the config's log,
    a path, or False/None for none; ``sinks`` get every record. A malformed case raises
    :class:`SequenceError` before its first cycle; an error of the rig during the case makes it
    ERROR, Ctrl-C ABORTED (the record says why); the teardown steps run in either case.
    """
    seq = plan.sequence
    config = load_config(seq.rig)
    origins = _override_params(config, plan.body)
    params = {k: _fmt(v) for k, v in plan.params.items()}
    try:
        run_plan = plan_run(config, roles=roles or seq.roles, bus=_bus(config, bus, channel), clock=clock,
                            observe=True)
        rig = Rig(run_plan, log_path=log_path, sinks=sinks)
    except ConfigError as exc:
        text = str(exc)
        for pos in origins.values():
            at = f"{pos}: "
            if at in text:
                raise SequenceError(pos, text[text.index(at) + len(at):]) from None
        raise
    except (RigError, OSError) as exc:
        message = " ".join(f"{type(exc).__name__}: {exc}".split())
        record = CaseRecord(plan.id, plan.name, params, plan.tags, Verdict.ERROR, 0, 0, error=message)
        return CaseResult(record, None, {})
    with rig:
        _Binding(rig).check(plan.body)
        rig.attach(f"sequence/{seq.name}", seq.text.encode(), "application/yaml")
        names = dict.fromkeys(n for c in plan.body.conditions() for n in sorted(c.expr.names)
                              if not n.startswith("stats."))
        names.update(dict.fromkeys(t.text for t in plan.body.targets()))
        series = _Series(rig, list(names))
        rig.add_hook(series.on_cycle)
        case = Case(rig, plan.name, case_id=plan.id, params=params, tags=plan.tags,
                    pos=SourcePos(str(seq.path), 1, 1))
        try:
            # the case records what broke (ERROR) or that Ctrl-C stopped it (ABORTED; the caller stops)
            with contextlib.suppress(Exception, KeyboardInterrupt), case:
                _Runner(case, plan.body).run()
        finally:
            rig.remove_hook(series.on_cycle)
        if case.record is None:  # the case always records itself on exit
            raise AssertionError(f"{plan.id}: the case left no record")
    return CaseResult(case.record, rig.log_path, series.data())
