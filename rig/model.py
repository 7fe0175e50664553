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
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import yaml

from rig.errors import ConfigError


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


class Params(Mapping[str, Any]):
    """Parameters of one model; ``params["k"]`` is the value, ``params.meta("k")`` the full record."""

    def __init__(self, entries: Mapping[str, Param], origin: str = "<inline>") -> None:
        self._entries = dict(entries)
        self.origin = origin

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
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(f'{self.origin}: parameter "{key}" must be a finite number, but got {value!r}.')
        if minimum is not None and value < minimum:
            raise ConfigError(
                f'{self.origin}: expected parameter "{key}" greater than or equal to {minimum}, but got {value}.'
            )
        if maximum is not None and value > maximum:
            raise ConfigError(
                f'{self.origin}: expected parameter "{key}" less than or equal to {maximum}, but got {value}.'
            )
        return float(value)

    def vector(self, key: str, *, length: int | None = None) -> list[float]:
        """A list of finite numbers."""
        value = self[key]
        if not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value
        ):
            raise ConfigError(f'{self.origin}: parameter "{key}" must be a list of finite numbers, but got {value!r}.')
        if length is not None and len(value) != length:
            raise ConfigError(
                f'{self.origin}: parameter "{key}" must have {length} elements, but got {len(value)}.'
            )
        return [float(v) for v in value]

    def with_overrides(self, overrides: Mapping[str, Any], origin: str) -> Params:
        """A copy with some values replaced (from a rig config); unknown names are an error."""
        entries = dict(self._entries)
        for key, value in overrides.items():
            if key not in entries:
                raise ConfigError(
                    f'{origin}: unknown parameter "{key}" for {self.origin} '
                    f"(have: {', '.join(sorted(entries))})."
                )
            old = entries[key]
            entries[key] = Param(value, old.unit, f"override in {origin}")
        return Params(entries, self.origin)

    def table(self) -> list[tuple[str, Any, str, str]]:
        """(name, value, unit, source) rows, for reports and log metadata."""
        return [(k, p.value, p.unit, p.source) for k, p in self._entries.items()]


def read_yaml(path: str | Path, what: str) -> tuple[Any, str]:
    """Parsed document and text of a YAML file; errors are one line naming the file (and the
    line and column of a syntax error). ``what`` names the file's role, e.g. "parameter file"."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read {what}: {exc.strerror or exc}.") from None
    try:
        return yaml.safe_load(text), text
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{p}: YAML error{where}: {problem}.") from None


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
    ``{"engine": {"x": 1}, ..., "self": {"step_s": 2}}``; an unknown prefix is a one-line error."""
    out: dict[str, dict[str, Any]] = {c: {} for c in (*components, "self")}
    for key, value in params.items():
        head, dot, rest = str(key).partition(".")
        if dot and head in components:
            out[head][rest] = value
        elif not dot:
            out["self"][str(key)] = value
        else:
            raise ConfigError(
                f'{origin}: parameter "{key}" names no component (prefix with one of {", ".join(components)}).'
            )
    return out


class Model:
    """Base of plant models and controllers.

    Subclasses declare ``INPUTS``/``OUTPUTS`` (name -> :class:`Port`) and
    ``PARAMS_FILE`` (their default parameter YAML beside the module), and
    implement :meth:`reset` and :meth:`step`. ``inputs``/``outputs`` are plain
    dicts of floats so the rig can copy values in and out without calls.
    """

    INPUTS: ClassVar[Mapping[str, Port]] = {}
    OUTPUTS: ClassVar[Mapping[str, Port]] = {}
    PARAMS_FILE: ClassVar[Path | None] = None

    def __init__(self, params: Params | Mapping[str, Any] | str | Path | None = None) -> None:
        self.params: Params = self.resolve_params(params)
        self.inputs: dict[str, float] = {k: p.default for k, p in self.INPUTS.items()}
        self.outputs: dict[str, float] = {k: p.default for k, p in self.OUTPUTS.items()}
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
