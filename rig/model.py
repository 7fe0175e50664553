"""What every plant model and controller is: ports, states, parameters and ``step``.

Models know nothing of the bus, the codec or the log. They are used on their own
in a script or a notebook::

    m = FuelMeteringSystem()          # parameters from its YAML file
    m.inputs["command_v"] = 2.0
    for k in range(1000):
        m.step(k * 1e-3, 1e-3)
    print(m.outputs["flow_pph"])

The rig binds their ports to DBC signals. This module imports nothing else of
the rig except its errors, so using a model does not pull in the runtime.

Parameter files are YAML mappings ``name: {value, unit, source}``: every value
has a unit and a source (a seed equation, another seed, or ``chosen: reason``).
"""

from __future__ import annotations

import math
import os
import re
import stat
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Final

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from rig.errors import ConfigError

MAX_YAML_BYTES: Final = 16 * 1024 * 1024
"""The largest YAML file (rig config, parameter file) :func:`read_yaml` reads."""

MAX_ALIAS_NODES: Final = 10_000
"""How many nodes YAML aliases may add to a document when expanded (a "billion laughs" adds 10^9)."""

MAX_YAML_DEPTH: Final = 100
"""How deep YAML collections may nest (Python's recursion limit would stop the parser anyway)."""

_MERGE_TAG: Final = "tag:yaml.org,2002:merge"


@dataclass(frozen=True)
class Port:
    """A model input or output: its unit, its value before anything is set, a description."""

    unit: str
    default: float = 0.0
    doc: str = ""


@dataclass(frozen=True)
class Param:
    """One parameter value with its unit and where the value comes from."""

    value: Any
    unit: str
    source: str


class Overrides(dict[str, Any]):
    """Parameter overrides with the place they come from, for one-line errors that name it.

    A rig config gives a node's ``params:`` mapping as ``Overrides(values,
    "configs/x.yaml: nodes.fms.params")``; a model passes it on like any mapping, and
    :meth:`Params.with_overrides` blames that place (and not the model's parameter file)
    for an unknown name or a wrong value. ``prefix`` is the key prefix of a component's
    share of a composite model's overrides (``"engine."``, see :func:`split_component_overrides`).
    """

    def __init__(self, values: Mapping[str, Any], origin: str, prefix: str = "") -> None:
        super().__init__(values)
        self.origin = origin
        self.prefix = prefix


def _short(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to about ``limit`` characters (a config may hold long tables)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 3]}..."


def _kind(value: Any) -> str | None:
    """What a parameter value is, in words; None for a null value (any override fits it)."""
    if value is None:
        return None
    if isinstance(value, bool):
        return "true or false"
    if isinstance(value, int | float):
        return "a finite number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, Mapping):
        return "a mapping"
    return type(value).__name__


class Params(Mapping[str, Any]):
    """Parameters of one model; ``params["k"]`` is the value, ``params.meta("k")`` the full record.

    ``origin`` names where the parameters come from (a parameter file); an overridden value
    comes from elsewhere, which :meth:`origin_of` tells (``configs/x.yaml: nodes.fms.params.k``).
    """

    def __init__(
        self, entries: Mapping[str, Param], origin: str = "<inline>", *, where: Mapping[str, str] | None = None
    ) -> None:
        self._entries = dict(entries)
        self.origin = origin
        self._where = dict(where or {})

    def origin_of(self, key: str) -> str:
        """Where the value of ``key`` comes from: the override's place, else :attr:`origin`."""
        return self._where.get(key, self.origin)

    def __getitem__(self, key: str) -> Any:
        try:
            return self._entries[key].value
        except KeyError:
            raise ConfigError(
                f'{self.origin}: parameter "{key}" is missing '
                f"(have: {', '.join(sorted(self._entries)) or 'none'})."
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def meta(self, key: str) -> Param:
        self[key]  # raises the one-line error
        return self._entries[key]

    def number(self, key: str, *, minimum: float | None = None, maximum: float | None = None) -> float:
        """A finite scalar parameter, range-checked with a one-line error."""
        value = self[key]
        where = self.origin_of(key)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(f'{where}: parameter "{key}" must be a finite number, but got {_short(value)}.')
        if minimum is not None and value < minimum:
            raise ConfigError(
                f'{where}: expected parameter "{key}" greater than or equal to {minimum}, but got {value}.'
            )
        if maximum is not None and value > maximum:
            raise ConfigError(
                f'{where}: expected parameter "{key}" less than or equal to {maximum}, but got {value}.'
            )
        return float(value)

    def vector(self, key: str, *, length: int | None = None) -> list[float]:
        """A list of finite numbers."""
        value = self[key]
        where = self.origin_of(key)
        if not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value
        ):
            raise ConfigError(f'{where}: parameter "{key}" must be a list of finite numbers, but got {_short(value)}.')
        if length is not None and len(value) != length:
            raise ConfigError(
                f'{where}: parameter "{key}" must have {length} elements, but got {len(value)}.'
            )
        return [float(v) for v in value]

    def with_overrides(self, overrides: Mapping[str, Any], origin: str) -> Params:
        """A copy with some values replaced (from a rig config).

        ``origin`` names where the overrides come from; an :class:`Overrides` mapping names
        its own place instead. An unknown name, or a value of another kind than the one it
        replaces (a string for a number, a number for true/false ...), is a one-line error
        naming that place; later errors on an overridden value name it too (:meth:`origin_of`).
        A plain mapping's values are blamed on the parameter file, as before.
        """
        prefix = ""
        placed = isinstance(overrides, Overrides)
        if isinstance(overrides, Overrides):
            origin, prefix = overrides.origin, overrides.prefix
        entries = dict(self._entries)
        where = dict(self._where)
        for key, value in overrides.items():
            label = f"{prefix}{key}"
            if key not in entries:
                raise ConfigError(
                    f'{origin}: unknown parameter "{label}" '
                    f"(parameters of {self.origin}: {', '.join(sorted(entries)) or 'none'})."
                )
            old = entries[key]
            here = f"{origin}.{label}" if placed else origin
            expected, got = _kind(old.value), _kind(value)
            if expected is not None and got != expected:
                raise ConfigError(
                    f'{here}: parameter "{label}" must be {expected} like {_short(old.value)} '
                    f"in {self.origin}, but got {_short(value)}."
                )
            entries[key] = Param(value, old.unit, f"override in {origin}")
            if placed:
                where[key] = here
        return Params(entries, self.origin, where=where)

    def table(self) -> list[tuple[str, Any, str, str]]:
        """(name, value, unit, source) rows, for reports and log metadata."""
        return [(k, p.value, p.unit, p.source) for k, p in self._entries.items()]


class RigLoader(yaml.SafeLoader):
    """PyYAML's safe loader, stricter: a duplicate key, a recursive alias or aliases that expand
    the document by more than :data:`MAX_ALIAS_NODES` nodes are errors (with their line), found
    on the composed node graph before any Python object is built. ``1e3`` is a number, as in
    YAML 1.2 (YAML 1.1 wants a dot, ``1.0e3``, and PyYAML reads ``1e3`` as a string)."""

    _depth = 0

    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                event = self.peek_event()  # type: ignore[no-untyped-call]
                raise ComposerError(None, None, f"collections nested deeper than {MAX_YAML_DEPTH} levels",
                                    event.start_mark)
            node: Node | None = super().compose_node(parent, index)
            return node
        finally:
            self._depth -= 1

    def compose_document(self) -> Node | None:
        node: Node | None = super().compose_document()
        if node is not None:
            self._check_graph(node)
        return node

    def construct_object(self, node: Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except (ValueError, OverflowError) as exc:  # e.g. "2001-13-45" as a timestamp, "!!int x"
            raise ConstructorError(None, None, f"cannot read {node.tag.rsplit(':', 1)[-1]} value: {exc}",
                                   node.start_mark) from None

    @staticmethod
    def _children(node: Node) -> list[Node]:
        if isinstance(node, MappingNode):
            return [n for pair in node.value for n in pair]
        if isinstance(node, SequenceNode):
            return list(node.value)
        return []

    def _check_graph(self, root: Node) -> None:
        size: dict[int, int] = {}  # expanded node count of each node done
        open_: set[int] = set()  # nodes whose children are being visited (a cycle comes back to one)
        added = 0  # nodes the aliases add when expanded
        stack: list[tuple[Node, bool]] = [(root, False)]
        while stack:
            node, done = stack.pop()
            key = id(node)
            children = self._children(node)
            if done:
                open_.discard(key)
                size[key] = 1 + sum(size[id(c)] for c in children)
                continue
            if key in size:  # an alias of a node already read
                added += size[key]
                if added > MAX_ALIAS_NODES:
                    raise ConstructorError(
                        None, None,
                        f"aliases expand the document by more than {MAX_ALIAS_NODES} nodes "
                        f"(the node aliased here expands to {size[key]}); refused",
                        node.start_mark,
                    )
                continue
            if key in open_:
                raise ConstructorError(None, None, "recursive alias (a node that contains itself)", node.start_mark)
            if isinstance(node, MappingNode):
                self._check_keys(node)
            open_.add(key)
            stack.append((node, True))
            stack.extend((c, False) for c in reversed(children))

    def _check_keys(self, node: MappingNode) -> None:
        first: dict[Any, Node] = {}
        for key_node, _ in node.value:
            if not isinstance(key_node, ScalarNode) or key_node.tag == _MERGE_TAG:
                continue  # "<<: *base" merges keys that the mapping's own keys may override
            key = self.construct_object(key_node)
            try:
                seen = first.get(key)
            except TypeError:
                continue  # unhashable: the constructor reports it
            if seen is not None:
                raise ConstructorError(
                    None, None, f'duplicate key "{key}" (first at line {seen.start_mark.line + 1})',
                    key_node.start_mark,
                )
            first[key] = key_node


RigLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"), list("-+0123456789")
)


def read_text(path: str | Path, what: str, *, max_bytes: int, encoding: str = "utf-8") -> str:
    """The text of a file of at most ``max_bytes`` (a device such as /dev/zero included) in UTF-8
    (``encoding`` "utf-8-sig" also drops a byte-order mark); errors are one ConfigError line
    naming the file and ``what`` it is (e.g. "parameter file")."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            data = f.read(max_bytes + 1)
            info = os.fstat(f.fileno())
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read {what}: {exc.strerror or exc}.") from None
    if len(data) > max_bytes:
        got = f"{info.st_size} bytes" if stat.S_ISREG(info.st_mode) else "more"
        raise ConfigError(f"{p}: expected a {what} of at most {max_bytes} bytes, but got {got}.")
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(
            f"{p}: expected a {what} in UTF-8, but byte 0x{data[exc.start]:02X} at line {line} is not UTF-8."
        ) from None


def read_yaml(path: str | Path, what: str, *, max_bytes: int = MAX_YAML_BYTES) -> tuple[Any, str]:
    """Parsed document and text of a YAML file; errors are one line naming the file (and the
    line and column of a syntax error, a duplicate key, an alias expansion refused).

    ``what`` names the file's role, e.g. "parameter file". At most ``max_bytes`` are read
    (a device such as /dev/zero included); the text must be UTF-8.
    """
    p = Path(path)
    text = read_text(p, what, max_bytes=max_bytes)
    try:
        return yaml.load(text, Loader=RigLoader), text
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        context = getattr(exc, "context", None)
        if context and problem.startswith("but "):  # "expected a single document ..., but found another"
            problem = f"{context}, {problem}"
        raise ConfigError(f"{p}: YAML error{where}: {problem}.") from None
    except RecursionError:  # a key nested deep inside a key (compose_node counts only values)
        raise ConfigError(f"{p}: YAML error: collections nested too deep to read.") from None


def load_params(path: str | Path) -> Params:
    """Read a parameter YAML file: ``name: {value: .., unit: .., source: ..}`` per entry."""
    doc, _ = read_yaml(path, "parameter file")
    return params_from_mapping(doc, str(path))


def params_from_mapping(doc: Any, origin: str) -> Params:
    """Validate a parsed parameter document (see :func:`load_params`)."""
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{origin}: a parameter file must be a mapping of name -> {{value, unit, source}}.")
    entries: dict[str, Param] = {}
    for name, entry in doc.items():
        if not isinstance(entry, Mapping):
            raise ConfigError(f'{origin}: parameter "{name}" must be a mapping with value, unit and source.')
        missing = [k for k in ("value", "unit", "source") if k not in entry]
        if missing:
            raise ConfigError(f'{origin}: parameter "{name}" lacks {", ".join(missing)}.')
        extra = sorted(set(entry) - {"value", "unit", "source", "note"})
        if extra:
            raise ConfigError(f'{origin}: parameter "{name}" has unknown key(s) {", ".join(extra)}.')
        if not str(entry["source"]).strip():
            raise ConfigError(f'{origin}: parameter "{name}" has an empty source.')
        entries[str(name)] = Param(entry["value"], str(entry["unit"]), str(entry["source"]))
    return Params(entries, origin)


def split_component_overrides(params: Mapping[str, Any], components: tuple[str, ...], origin: str) -> dict[str, dict[str, Any]]:
    """Overrides for a composite model: ``{"engine.x": 1, "step_s": 2}`` ->
    ``{"engine": {"x": 1}, ..., "self": {"step_s": 2}}``; an unknown prefix is a one-line error.

    When ``params`` is an :class:`Overrides`, so is each share (same place, the component's
    prefix), and errors name that place instead of ``origin``."""
    prefix = ""
    if isinstance(params, Overrides):
        origin, prefix = params.origin, params.prefix
        out: dict[str, dict[str, Any]] = {c: Overrides({}, origin, f"{prefix}{c}.") for c in components}
        out["self"] = Overrides({}, origin, prefix)
    else:
        out = {c: {} for c in (*components, "self")}
    for key, value in params.items():
        head, dot, rest = str(key).partition(".")
        if dot and head in components:
            out[head][rest] = value
        elif not dot:
            out["self"][str(key)] = value
        else:
            raise ConfigError(
                f'{origin}: parameter "{prefix}{key}" names no component (prefix with one of {", ".join(components)}).'
            )
    return out


@dataclass(frozen=True)
class ModelEvent:
    """Something a model reports once, e.g. a mode transition or an abort, at model time ``t_s`` [s].

    A model appends it to its ``pending_events``; the rig logs it on ``/rig/events`` (kind
    ``model``, the node's name in front of ``text``) after the step and empties the list. Used
    alone, a model's events stay in the list for the script to read.
    """

    t_s: float
    kind: str  # a short tag, e.g. "mode"
    text: str  # one line, e.g. "Start -> Accelerate (speed demand 30.0 km/h above speed 0.0 km/h)"
    fields: Mapping[str, float | str]


class Model:
    """Base of plant models and controllers.

    Subclasses declare ``INPUTS``/``OUTPUTS`` (name -> :class:`Port`) and
    ``PARAMS_FILE`` (their default parameter YAML beside the module), and
    implement :meth:`reset` and :meth:`step`. ``inputs``/``outputs`` are plain
    dicts of floats so the rig can copy values in and out without calls.
    ``pending_events`` holds the :class:`ModelEvent` a step reported, until the rig logs them.
    """

    INPUTS: ClassVar[Mapping[str, Port]] = {}
    OUTPUTS: ClassVar[Mapping[str, Port]] = {}
    PARAMS_FILE: ClassVar[Path | None] = None

    def __init__(self, params: Params | Mapping[str, Any] | str | Path | None = None) -> None:
        self.params: Params = self.resolve_params(params)
        self.inputs: dict[str, float] = {k: p.default for k, p in self.INPUTS.items()}
        self.outputs: dict[str, float] = {k: p.default for k, p in self.OUTPUTS.items()}
        self.pending_events: list[ModelEvent] = []
        self.reset()

    @classmethod
    def declared_ports(
        cls, params: Params | Mapping[str, Any] | str | Path | None = None
    ) -> tuple[Mapping[str, Port], Mapping[str, Port]]:
        """(inputs, outputs) a model built with ``params`` has, without building it.

        The class's ``INPUTS``/``OUTPUTS``; a model whose ports depend on its parameters overrides it.
        """
        return cls.INPUTS, cls.OUTPUTS

    @classmethod
    def resolve_params(cls, params: Params | Mapping[str, Any] | str | Path | None) -> Params:
        if isinstance(params, Params):
            return params
        if isinstance(params, str | Path):
            return load_params(params)
        base = load_params(cls.PARAMS_FILE) if cls.PARAMS_FILE is not None else Params({}, cls.__name__)
        if params:
            return base.with_overrides(params, f"{cls.__name__} overrides")
        return base

    def reset(self) -> None:
        """Put states back to their initial values."""

    def step(self, t: float, dt: float) -> None:
        """Advance from ``t`` to ``t + dt`` [s] with the current inputs; update outputs."""
        raise NotImplementedError

    def states(self) -> dict[str, float]:
        """Named state values, for logging."""
        return {}

    def close(self) -> None:
        """Release what the model holds (the rig calls it when the run's resources close)."""
