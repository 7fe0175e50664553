"""Plot a run log: stacked panels of signals over a shared time axis, written as a PNG.

What is plotted comes from the MCAP log alone: decoded CAN signals (``/signals/<Message>``,
named ``Message.Signal``) and node values (``/nodes/<node>``, named ``node:node.port``). Signal
units and value tables come from the DBCs attached to the log; a node port's unit from the log's
``ports/<node>`` metadata record (port name -> JSON ``{"direction", "unit", "signal"}``, written
by the loop). A log without that record for a node (older logs) gets the port name's suffix
(``_rpm``, ``_nm``, ``_mps3`` ...) as unit. Nothing is imported from the models or re-read from
the config.

What to draw is a *layout* or a *series list*. A layout is a YAML file (``*.plot.yaml``) beside
the rig configs, loaded by :func:`load_layout`::

    configs: [fhev_plant.yaml]          # optional: other configs here plotted with this layout
    panels:                             # one subplot each, top to bottom
      - title: Speeds                   # required
        quantity: speed                 # optional: the y label's word before the unit
        series:                         # required, at least one
          - ref: ECM_Engine.Eng_Speed|node:powertrain.engine_speed_rpm   # alternatives, first in log wins
            label: engine               # optional: legend text (default: the ref)
            step: false                 # optional: draw a staircase (states, enums)
            optional: false             # optional: leave out silently when not in the log

A ref is ``Message.Signal`` or ``node:node.port``. An unknown key, a missing or mistyped value or
a bad ref is one :class:`~rig.errors.ConfigError` line naming the file and the key.

Without a layout or series, the layout of a run is found beside the config it was run from (the
``config`` of the log's ``run`` metadata record, as given to ``rig run``, relative to the working
directory): ``<config stem>.plot.yaml``, else the ``*.plot.yaml`` there whose ``configs`` list
names the config's file. No layout found is one :class:`~rig.errors.LogError` line that says to
give one. :func:`resolve_layout` also takes a shipped layout's bare name (``fhev_engine_start``,
``emfs_fuel``: the files in :data:`SHIPPED_LAYOUT_DIR`).

A series list (``ECM_Engine.Eng_Speed``, ``node:powertrain.jerk_mps3``; ``signal:M.S``,
``/signals/M.S`` and ``/nodes/n.port`` are accepted too; items may hold comma-separated refs) is
drawn one panel per unit.

Time is in seconds from the log start (the first message of any channel); ``t_from``/``t_to``
cut a window out of that. In a panel, series of a second unit go on a right-hand axis.
A series that is not in the log is left out and named in its panel's legend title; a panel
with none of its series is left out and named in the figure's subtitle; a layout's optional
series (``VCU_StartPhase`` when no VCU ran) are left out silently. No series at all, or no
sample inside the window, is one :class:`~rig.errors.LogError` line.

matplotlib is an optional dependency (``pip install 'hil-rig[plot]'``), imported only when a
figure is drawn; the figure is rendered with the Agg canvas directly, so no display is needed
and the process-wide pyplot backend is left alone.
"""

from __future__ import annotations

import json
import math
from array import array
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, Final

from rig.errors import ConfigError, LogError, RigError
from rig.log.reader import iter_messages, read_attachments, read_info, read_metadata
from rig.log.schemas import TOPIC_NODES_PREFIX, TOPIC_SIGNALS_PREFIX
from rig.model import read_yaml

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

PathLike = str | Path

INSTALL_HINT: Final = "pip install 'hil-rig[plot]'"
PANEL_HEIGHT_IN: Final = 1.9
FIG_WIDTH_IN: Final = 11.0
DPI: Final = 100

#: a layout file's name ends with this; the part before it is the layout's name
LAYOUT_SUFFIX: Final = ".plot.yaml"
#: the layouts shipped beside the project's rig configs (a source checkout or editable install)
SHIPPED_LAYOUT_DIR: Final = Path(__file__).resolve().parents[1] / "configs"
#: metadata record name prefix of a node's port descriptions (``ports/<node>``)
PORTS_RECORD_PREFIX: Final = "ports/"


class PlotDependencyError(RigError, ImportError):
    """matplotlib is not installed."""


# ---------------------------------------------------------------------- layouts
@dataclass(frozen=True)
class Series:
    """One line of a panel.

    ``ref`` names the value (``Message.Signal`` or ``node:node.port``); alternatives separated
    by ``|`` are tried in order and the first one in the log is drawn. ``step`` draws a
    staircase (states, enums); an ``optional`` series is left out silently when absent.
    """

    ref: str
    label: str = ""
    step: bool = False
    optional: bool = False


@dataclass(frozen=True)
class Panel:
    """One subplot: a title, the y label's quantity, and its series."""

    title: str
    quantity: str
    series: tuple[Series, ...]


@dataclass(frozen=True)
class Layout:
    """A plot layout file: its name (file name without ``.plot.yaml``), panels, and the other
    configs of its directory it is the layout of."""

    name: str
    path: Path
    panels: tuple[Panel, ...]
    configs: tuple[str, ...] = ()


@dataclass(frozen=True)
class _Ref:
    kind: str  # "signal" | "node"
    owner: str  # message or node name
    name: str  # signal or port name

    @property
    def topic(self) -> str:
        prefix = TOPIC_SIGNALS_PREFIX if self.kind == "signal" else TOPIC_NODES_PREFIX
        return prefix + self.owner

    @property
    def text(self) -> str:
        return (
            f"{self.owner}.{self.name}"
            if self.kind == "signal"
            else f"node:{self.owner}.{self.name}"
        )


def parse_ref(text: str) -> _Ref:
    """``Message.Signal``, ``signal:M.S``, ``/signals/M.S``, ``node:n.port`` or ``/nodes/n.port``."""
    s = text.strip()
    kind = "signal"
    for prefix, k in (
        ("signal:", "signal"),
        (TOPIC_SIGNALS_PREFIX, "signal"),
        ("node:", "node"),
        (TOPIC_NODES_PREFIX, "node"),
    ):
        if s.startswith(prefix):
            kind, s = k, s[len(prefix) :]
            break
    owner, dot, name = s.partition(".")
    if not dot or not owner or not name or "/" in owner:
        form = "node.port" if kind == "node" else "Message.Signal"
        raise ConfigError(f'series "{text}": expected {form}')
    return _Ref(kind, owner, name)


def parse_series(items: Iterable[str]) -> tuple[Series, ...]:
    """A series list: refs, each item possibly holding several separated by commas."""
    series = tuple(Series(part.strip()) for item in items for part in item.split(",") if part.strip())
    if not series:
        raise ConfigError("no series given to plot")
    for s in series:
        parse_ref(s.ref)  # one-line error now rather than a missing note later
    return series


_LAYOUT_KEYS: Final = ("configs", "panels")
_PANEL_KEYS: Final = ("title", "quantity", "series")
_SERIES_KEYS: Final = ("ref", "label", "step", "optional")


@dataclass(frozen=True)
class _At:
    """Where in a layout file a value is, for errors: ``file: panels[0].series[1]``."""

    file: str
    key: str = ""

    def __str__(self) -> str:
        return f"{self.file}: {self.key}" if self.key else self.file

    def sub(self, key: str) -> _At:
        return _At(self.file, f"{self.key}.{key}" if self.key and not key.startswith("[") else self.key + key)


def _mapping(doc: Any, at: _At, keys: Sequence[str], required: Sequence[str]) -> Mapping[str, Any]:
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{at}: must be a mapping with keys {', '.join(keys)}, but got {doc!r}.")
    for key in doc:
        if key not in keys:
            raise ConfigError(f'{at}: unknown key "{key}" (keys: {", ".join(keys)}).')
    for key in required:
        if key not in doc:
            raise ConfigError(f'{at}: missing key "{key}".')
    return doc


def _typed(doc: Mapping[str, Any], key: str, kind: type, default: Any, at: _At) -> Any:
    value = doc.get(key, default)
    if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
        raise ConfigError(f"{at.sub(key)}: must be a {kind.__name__}, but got {value!r}.")
    return value


def _list(doc: Mapping[str, Any], key: str, at: _At) -> list[Any]:
    value = doc.get(key)
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{at.sub(key)}: must be a non-empty list, but got {value!r}.")
    return value


def parse_layout(doc: Any, path: PathLike) -> Layout:
    """Validate a parsed layout document (see the module docstring); ``path`` names it in errors."""
    p = Path(path)
    at = _At(str(p))
    top = _mapping(doc, at, _LAYOUT_KEYS, ("panels",))
    configs = top.get("configs", [])
    if not isinstance(configs, list) or not all(isinstance(c, str) and c for c in configs):
        raise ConfigError(f"{at.sub('configs')}: must be a list of config file names, but got {configs!r}.")
    panels: list[Panel] = []
    for i, pdoc in enumerate(_list(top, "panels", at)):
        pat = at.sub("panels").sub(f"[{i}]")
        pm = _mapping(pdoc, pat, _PANEL_KEYS, ("title", "series"))
        series: list[Series] = []
        for j, sdoc in enumerate(_list(pm, "series", pat)):
            sat = pat.sub("series").sub(f"[{j}]")
            sm = _mapping(sdoc, sat, _SERIES_KEYS, ("ref",))
            ref = _typed(sm, "ref", str, "", sat)
            for alt in ref.split("|"):
                try:
                    parse_ref(alt)
                except ConfigError:
                    raise ConfigError(
                        f'{sat.sub("ref")}: expected Message.Signal or node:node.port (alternatives '
                        f'separated by "|"), but got "{ref}".'
                    ) from None
            series.append(
                Series(
                    ref,
                    _typed(sm, "label", str, "", sat),
                    _typed(sm, "step", bool, False, sat),
                    _typed(sm, "optional", bool, False, sat),
                )
            )
        panels.append(
            Panel(_typed(pm, "title", str, "", pat), _typed(pm, "quantity", str, "", pat), tuple(series))
        )
    name = p.name[: -len(LAYOUT_SUFFIX)] if p.name.endswith(LAYOUT_SUFFIX) else p.stem
    return Layout(name, p, tuple(panels), tuple(configs))


def load_layout(path: PathLike) -> Layout:
    """Read and validate a layout file (``*.plot.yaml``)."""
    doc, _ = read_yaml(path, "plot layout")
    return parse_layout(doc, path)


def resolve_layout(spec: PathLike) -> Layout:
    """A layout file's path, or the bare name of a shipped layout (``fhev_engine_start``)."""
    text = str(spec).strip()
    if isinstance(spec, Path) or text.endswith((".yaml", ".yml")) or "/" in text or "\\" in text:
        return load_layout(spec)
    shipped = SHIPPED_LAYOUT_DIR / f"{text}{LAYOUT_SUFFIX}"
    if not text or not shipped.is_file():
        names = sorted(p.name[: -len(LAYOUT_SUFFIX)] for p in SHIPPED_LAYOUT_DIR.glob(f"*{LAYOUT_SUFFIX}"))
        raise ConfigError(
            f'unknown plot layout "{text}": not a layout file (*{LAYOUT_SUFFIX}) nor a shipped '
            f"layout ({', '.join(names) or 'none'} in {SHIPPED_LAYOUT_DIR})."
        )
    return load_layout(shipped)


def layout_for_config(config: PathLike) -> Layout | None:
    """The layout of a rig config: ``<stem>.plot.yaml`` beside it, else the layout there whose
    ``configs`` lists the config's file name; None when there is none."""
    cfg = Path(config)
    own = cfg.with_name(cfg.stem + LAYOUT_SUFFIX)
    if own.is_file():
        return load_layout(own)
    if not cfg.parent.is_dir():
        return None
    listing = [
        layout
        for path in sorted(cfg.parent.glob(f"*{LAYOUT_SUFFIX}"))
        if cfg.name in (layout := load_layout(path)).configs
    ]
    if len(listing) > 1:
        raise ConfigError(
            f'{cfg}: {len(listing)} plot layouts list this config: '
            f'{" and ".join(str(la.path) for la in listing)}; keep it in one.'
        )
    return listing[0] if listing else None


# ---------------------------------------------------------------------- units
_UNIT_ALIASES: Final = {"r/min": "rpm", "m/s^3": "m/s³", "m/s^2": "m/s²", "-": "", "1": ""}
_SUFFIX_UNITS: Final = (
    ("_rpm", "rpm"),
    ("_nm", "Nm"),
    ("_bar", "bar"),
    ("_kpa", "kPa"),
    ("_pa", "Pa"),
    ("_mm", "mm"),
    ("_mps3", "m/s³"),
    ("_mps2", "m/s²"),
    ("_mps", "m/s"),
    ("_kmh", "km/h"),
    ("_pct", "%"),
    ("_deg", "deg"),
    ("_gps", "g/s"),
    ("_pph", "PPH"),
    ("_v", "V"),
    ("_a", "A"),
    ("_n", "N"),
    ("_s", "s"),
)


def _norm_unit(unit: str | None) -> str:
    u = (unit or "").strip()
    return _UNIT_ALIASES.get(u, u)


@dataclass
class _Meta:
    """Units and value tables of the series, from the log's attachments."""

    signal_units: dict[tuple[str, str], str] = field(default_factory=dict)
    choices: dict[tuple[str, str], dict[int, str]] = field(default_factory=dict)
    node_units: dict[tuple[str, str], str] = field(default_factory=dict)

    def unit(self, ref: _Ref) -> str:
        key = (ref.owner, ref.name)
        if ref.kind == "signal" and key in self.signal_units:
            return self.signal_units[key]
        if ref.kind == "node" and key in self.node_units:
            return self.node_units[key]
        if ref.kind == "node":
            low = ref.name.lower()
            for suffix, unit in _SUFFIX_UNITS:
                if low.endswith(suffix):
                    return unit
        return ""


def _port_unit(text: str) -> str | None:
    """The unit of one ``ports/<node>`` entry, None when it is not the expected JSON object."""
    try:
        doc = json.loads(text)
    except ValueError:
        return None
    unit = doc.get("unit") if isinstance(doc, dict) else None
    return _norm_unit(unit) if isinstance(unit, str) else None


def _load_meta(attachments: Mapping[str, bytes], metadata: Mapping[str, Mapping[str, str]]) -> _Meta:
    meta = _Meta()
    for name, data in attachments.items():
        if name.lower().endswith(".dbc"):
            _dbc_meta(meta, data)
    for record, ports in metadata.items():
        if not record.startswith(PORTS_RECORD_PREFIX):
            continue
        node = record[len(PORTS_RECORD_PREFIX) :]
        for port, text in ports.items():
            unit = _port_unit(text)
            if unit is not None:  # a malformed entry only costs its unit (the suffix's instead)
                meta.node_units[(node, port)] = unit
    return meta


def _dbc_meta(meta: _Meta, data: bytes) -> None:
    try:
        import cantools

        db = cantools.database.Database(strict=False)
        db.add_dbc_string(data.decode("cp1252", errors="replace"))
    except Exception:  # a DBC that does not parse only costs the units
        return
    for msg in db.messages:
        for sig in msg.signals:
            key = (str(msg.name), str(sig.name))
            meta.signal_units[key] = _norm_unit(sig.unit)
            if sig.choices:
                meta.choices[key] = {int(k): str(v) for k, v in sig.choices.items()}


# ---------------------------------------------------------------------- data
@dataclass
class Line:
    """A drawn series: where it came from, its unit and its samples (s from log start)."""

    ref: str
    label: str
    unit: str
    t: list[float]
    v: list[float]
    step: bool = False
    choices: dict[int, str] | None = None


@dataclass
class PanelResult:
    """What one drawn panel shows."""

    title: str
    lines: list[Line]
    missing: list[str]
    units: list[str]


@dataclass
class Plot:
    """A drawn figure (matplotlib ``Figure``, Agg canvas) and what is on it.

    ``layout`` is the layout's name, "" for a series list. A context manager: :meth:`close`
    (safe twice) frees the figure.
    """

    figure: Figure
    layout: str
    panels: list[PanelResult]
    missing: list[str]
    problems: list[str]
    size_px: tuple[int, int]

    def save(self, out_png: PathLike) -> Path:
        """Write the figure as a PNG (its directory made if needed); LogError when it cannot."""
        out = Path(out_png)
        try:
            if out.parent and not out.parent.exists():
                out.parent.mkdir(parents=True, exist_ok=True)
            self.figure.savefig(out, format="png", dpi=DPI)
        except (OSError, ValueError) as exc:  # ValueError: e.g. a NUL byte in the path
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise LogError(f"{out}: cannot write plot: {reason}") from None
        return out

    def close(self) -> None:
        self.figure.clear()

    def __enter__(self) -> Plot:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _number(value: Any, choices: dict[str, int] | None) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool):
        return 1.0 if value else 0.0
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, str):
        if choices is not None and value in choices:
            return float(choices[value])
        try:
            return float(value)
        except ValueError:
            return math.nan
    return math.nan


def _read_series(
    path: PathLike,
    refs: Sequence[_Ref],
    t0_ns: int,
    meta: _Meta,
    problems: list[str],
) -> dict[_Ref, tuple[array[float], array[float]]]:
    """Samples of every ref whose field occurs in its topic at least once."""
    by_topic: dict[str, list[_Ref]] = {}
    for r in refs:
        by_topic.setdefault(r.topic, [])
        if r not in by_topic[r.topic]:
            by_topic[r.topic].append(r)
    rev: dict[_Ref, dict[str, int] | None] = {}
    for r in refs:
        table = meta.choices.get((r.owner, r.name)) if r.kind == "signal" else None
        rev[r] = {v: k for k, v in table.items()} if table else None
    out: dict[_Ref, tuple[array[float], array[float]]] = {}
    for topic, t_ns, obj in iter_messages(path, by_topic, problems=problems):
        t = (t_ns - t0_ns) / 1e9
        for r in by_topic[topic]:
            if r.name not in obj:
                continue
            ts, vs = out.get(r) or out.setdefault(r, (array("d"), array("d")))
            ts.append(t)
            vs.append(_number(obj[r.name], rev[r]))
    return out


def _window(
    ts: array[float], vs: array[float], t_from: float | None, t_to: float | None
) -> tuple[list[float], list[float]]:
    if t_from is None and t_to is None:
        return ts.tolist(), vs.tolist()
    lo = -math.inf if t_from is None else t_from
    hi = math.inf if t_to is None else t_to
    pairs = [(t, v) for t, v in zip(ts, vs, strict=True) if lo <= t <= hi]
    return [p[0] for p in pairs], [p[1] for p in pairs]


# ---------------------------------------------------------------------- drawing
def _matplotlib() -> Any:
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise PlotDependencyError(
            f"plotting needs matplotlib, which is not installed: {INSTALL_HINT}"
        ) from None
    return matplotlib, Figure, FigureCanvasAgg


def _unit_label(unit: str) -> str:
    return unit if unit else "-"


def _mark_steps(axes: Any, log_path: PathLike, start_ns: int, t_from: float | None, t_to: float | None) -> None:
    """Dotted vertical lines at the start of each test step (``/test/steps``), numbered, failed
    steps in red."""
    steps: list[tuple[float, int, str]] = []
    for _, log_ns, m in iter_messages(log_path, ["/test/steps"], problems=[]):
        t = (int(m.get("t_start_ns", log_ns - start_ns)) if "t_start_ns" in m else log_ns - start_ns) / 1e9
        if (t_from is None or t >= t_from) and (t_to is None or t <= t_to):
            steps.append((t, int(m.get("index", len(steps))), str(m.get("verdict", ""))))
    for ax in axes:
        for t, _index, verdict in steps:
            colour = "#c62828" if verdict in ("fail", "error") else "0.45"
            ax.axvline(t, color=colour, linestyle=":", linewidth=0.9, zorder=0)
    if steps:
        top = axes[0]
        for t, index, verdict in steps:
            top.annotate(str(index), (t, 1.0), xycoords=("data", "axes fraction"), fontsize=7,
                         color="#c62828" if verdict in ("fail", "error") else "0.35", ha="left", va="bottom")


def _draw_panel(ax: Axes, panel: PanelResult, quantity: str, colors: Sequence[str]) -> None:
    axes_by_unit: dict[str, Axes] = {}
    handles: list[Any] = []
    for i, line in enumerate(panel.lines):
        ax_u = axes_by_unit.get(line.unit)
        if ax_u is None:
            if not axes_by_unit:
                ax_u = ax
            elif len(axes_by_unit) == 1:
                ax_u = ax.twinx()
            else:  # a third unit shares the right-hand axis
                ax_u = list(axes_by_unit.values())[1]
            axes_by_unit[line.unit] = ax_u
        (h,) = ax_u.plot(
            line.t,
            line.v,
            color=colors[i % len(colors)],
            linewidth=1.1,
            linestyle="-" if ax_u is ax else "--",  # right-hand axis: dashed
            drawstyle="steps-post" if line.step else "default",
            label=f"{line.label} [{_unit_label(line.unit)}]" if line.label else line.ref,
        )
        handles.append(h)
    panel.units = list(axes_by_unit)
    left_units = [u for u, a in axes_by_unit.items() if a is ax]
    right_units = [u for u, a in axes_by_unit.items() if a is not ax]
    q = f"{quantity} " if quantity else ""
    ax.set_ylabel(f"{q}[{', '.join(_unit_label(u) for u in left_units)}]", fontsize=9)
    if right_units:
        right = next(a for a in axes_by_unit.values() if a is not ax)
        names = [ln.label for ln in panel.lines if ln.unit in right_units and ln.label]
        rq = f"{' / '.join(names)} " if names and len(names) <= 2 else ""
        right.set_ylabel(f"{rq}[{', '.join(_unit_label(u) for u in right_units)}]", fontsize=9)
        right.tick_params(labelsize=8)
    # enum ticks when one stepped series with a value table has its axis to itself
    for u, a in axes_by_unit.items():
        on_axis = [ln for ln in panel.lines if ln.unit == u]
        if len(on_axis) == 1 and on_axis[0].choices:
            table = on_axis[0].choices
            a.set_yticks(sorted(table), [table[k] for k in sorted(table)])
    ax.set_title(panel.title, loc="left", fontsize=10, fontweight="bold")
    ax.grid(True, alpha=0.35)
    ax.tick_params(labelsize=8)
    note = f"not in log: {', '.join(panel.missing)}" if panel.missing else None
    # above the plot area, right-aligned, on the topmost axes (a twin is drawn over ``ax``)
    top = list(axes_by_unit.values())[-1] if axes_by_unit else ax
    top.legend(
        handles=handles,
        loc="lower right",
        bbox_to_anchor=(1.0, 1.0),
        ncol=min(len(handles), 4),
        fontsize=8,
        title=note,
        title_fontsize=7,
        frameon=False,
        borderaxespad=0.2,
    )


def _run_layout(run: Mapping[str, str], where: str) -> Layout:
    """The layout found beside the run's config (see the module docstring), or a LogError."""
    config = run.get("config", "")
    run_name = run.get("name", "")
    layout = layout_for_config(config) if config else None
    if layout is not None:
        return layout
    run_txt = f'run "{run_name}"' if run_name else "the run"
    if not config:
        found = "its metadata names no config"
    else:
        stem = Path(config).stem
        found = f"no {stem}{LAYOUT_SUFFIX} beside its config {config} and no layout there lists it"
    raise LogError(
        f"{where}: no plot layout for {run_txt} ({found}); "
        f"give a layout file (--layout FILE{LAYOUT_SUFFIX}) or series (--signal/--node)"
    )


def build_plot(
    log_path: PathLike,
    *,
    layout: Layout | PathLike | None = None,
    series: Sequence[str] | None = None,
    t_from: float | None = None,
    t_to: float | None = None,
    title: str | None = None,
) -> Plot:
    """Read the log and draw the figure (not saved); see the module docstring.

    ``layout``: a :class:`Layout`, a layout file or a shipped layout's name; ``series``: a series
    list instead. With neither, the layout beside the run's config. ``t_from``/``t_to``: window in
    seconds from the log start. Raises LogError (log unreadable, nothing to plot, no layout),
    ConfigError (bad layout or series) or PlotDependencyError.
    """
    name = str(log_path)
    if layout is not None and series:
        raise ConfigError("give a plot layout or --signal/--node series, not both")
    if t_from is not None and t_to is not None and t_to <= t_from:
        raise ConfigError(f"time window {t_from:g} .. {t_to:g} s is empty")
    info = read_info(log_path, verify=False)  # iter_messages below reports any damage
    problems: list[str] = []
    metadata = read_metadata(log_path, problems=problems)
    run = metadata.get("run", {})
    run_name = run.get("name", "")
    chosen_layout: Layout | None
    panels: tuple[Panel, ...] = ()
    if series:
        chosen_layout = None
        panels = (Panel("", "", parse_series(series)),)  # split by unit once the units are known
    elif isinstance(layout, Layout):
        chosen_layout = layout
    elif layout is not None:
        chosen_layout = resolve_layout(layout)
    else:
        chosen_layout = _run_layout(run, name)
    if chosen_layout is not None:
        panels = chosen_layout.panels
    layout_name = chosen_layout.name if chosen_layout is not None else ""
    if info.start_ns is None:
        raise LogError(f"{name}: no messages in the log, nothing to plot")
    present_topics = {c.topic for c in info.channels if c.count > 0}
    attachments = read_attachments(log_path, problems=problems)
    meta = _load_meta(attachments, metadata)

    candidates: dict[Series, list[_Ref]] = {
        s: [parse_ref(alt) for alt in s.ref.split("|")] for p in panels for s in p.series
    }
    wanted = [r for refs in candidates.values() for r in refs if r.topic in present_topics]
    data = _read_series(log_path, wanted, info.start_ns, meta, problems)

    # pick each series' first alternative that has samples
    chosen: dict[Series, tuple[_Ref, list[float], list[float]] | None] = {}
    outside_window: list[str] = []
    for s, refs in candidates.items():
        chosen[s] = None
        for r in refs:
            if r in data:
                ts, vs = _window(*data[r], t_from, t_to)
                if ts:
                    chosen[s] = (r, ts, vs)
                else:
                    outside_window.append(r.text)
                break

    results: list[tuple[PanelResult, str]] = []
    figure_missing: list[str] = []
    if chosen_layout is None:  # a series list: one panel per unit, in order of first appearance
        by_unit: dict[str, PanelResult] = {}
        absent: list[_Ref] = []
        for s, refs in candidates.items():
            c = chosen[s]
            if c is None:
                absent.append(refs[0])
                continue
            r, ts, vs = c
            table = meta.choices.get((r.owner, r.name)) if r.kind == "signal" else None
            unit = meta.unit(r)
            step = bool(table) or (r.kind == "node" and unit == "")
            title_u = f"unit: {unit}" if unit else "no unit"
            pr = by_unit.setdefault(unit, PanelResult(title_u, [], [], []))
            pr.lines.append(Line(r.text, "", unit, ts, vs, step, table))
        for r in absent:  # noted in the panel of its unit (known from the DBC) if there is one
            known = (r.owner, r.name) in meta.signal_units or (r.owner, r.name) in meta.node_units
            pr_u = by_unit.get(meta.unit(r)) if known else None
            (pr_u.missing if pr_u is not None else figure_missing).append(r.text)
        results.extend((pr, "") for pr in by_unit.values())
    else:
        for p in panels:
            pr = PanelResult(p.title, [], [], [])
            for s in p.series:
                c = chosen[s]
                refs = candidates[s]
                if c is None:
                    if not s.optional:
                        pr.missing.append(refs[0].text)
                    continue
                r, ts, vs = c
                table = meta.choices.get((r.owner, r.name)) if r.kind == "signal" else None
                pr.lines.append(Line(r.text, s.label, meta.unit(r), ts, vs, s.step, table))
            if pr.lines:
                results.append((pr, p.quantity))
            else:
                figure_missing.extend(pr.missing)

    if not results:
        what = f'layout "{layout_name}"' if chosen_layout is not None else "the series"
        run_txt = f' (run "{run_name}")' if run_name else ""
        if outside_window:
            end = (info.end_ns - info.start_ns) / 1e9 if info.end_ns is not None else 0.0
            lo = "the start" if t_from is None else f"{t_from:g} s"
            hi = "the end" if t_to is None else f"{t_to:g} s"
            raise LogError(
                f"{name}: no samples of {what} between {lo} and {hi} "
                f"(the log spans 0 .. {end:.3f} s)"
            )
        listed = ", ".join(refs[0].text for refs in candidates.values())
        raise LogError(f"{name}{run_txt}: none of the series of {what} is in the log: {listed}")

    _mpl, figure_cls, canvas_cls = _matplotlib()
    n = len(results)
    height = PANEL_HEIGHT_IN * n + 1.0
    fig: Figure = figure_cls(figsize=(FIG_WIDTH_IN, height), dpi=DPI, layout="constrained")
    canvas_cls(fig)
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    colors = [f"C{i}" for i in range(10)]
    for ax, (pr, quantity) in zip(axes, results, strict=True):
        _draw_panel(ax, pr, quantity, colors)
    if "/test/steps" in present_topics:  # a test sequence ran: its step boundaries
        _mark_steps(axes, log_path, info.start_ns, t_from, t_to)
    end_s = (info.end_ns - info.start_ns) / 1e9 if info.end_ns is not None else None
    lo_x = 0.0 if t_from is None else t_from
    hi_x = end_s if t_to is None else t_to
    if hi_x is not None and hi_x > lo_x:
        axes[0].set_xlim(lo_x, hi_x)
    axes[-1].set_xlabel("time from log start [s]", fontsize=9)

    head = title
    if head is None:
        roles = run.get("roles", "").replace(",", "+")
        clock = run.get("clock", "")
        extra = ", ".join(x for x in (roles, f"{clock} clock" if clock else "") if x)
        head = f"{run_name or Path(name).stem}" + (f" ({extra})" if extra else "")
        head += f" - {Path(name).name}"
    sub: list[str] = []
    if figure_missing:
        sub.append(f"not in log: {', '.join(figure_missing)}")
    if not info.complete or problems:
        sub.append("log damaged or incomplete: some samples may be missing")
    fig.suptitle(head + ("\n" + "; ".join(sub) if sub else ""), fontsize=11)
    if info.problem and info.problem not in problems:
        problems.insert(0, info.problem)
    w, h = fig.canvas.get_width_height()
    return Plot(
        figure=fig,
        layout=layout_name,
        panels=[pr for pr, _ in results],
        missing=figure_missing,
        problems=problems,
        size_px=(int(w), int(h)),
    )


def plot_run(
    log_path: PathLike,
    out_png: PathLike,
    *,
    layout: Layout | PathLike | None = None,
    series: Sequence[str] | None = None,
    t_from: float | None = None,
    t_to: float | None = None,
    title: str | None = None,
) -> Path:
    """Plot a run log into a PNG and return its path (arguments as :func:`build_plot`)."""
    with build_plot(
        log_path, layout=layout, series=series, t_from=t_from, t_to=t_to, title=title
    ) as plot:
        return plot.save(out_png)


__all__ = [
    "LAYOUT_SUFFIX",
    "PORTS_RECORD_PREFIX",
    "SHIPPED_LAYOUT_DIR",
    "Layout",
    "Line",
    "Panel",
    "PanelResult",
    "Plot",
    "PlotDependencyError",
    "Series",
    "build_plot",
    "layout_for_config",
    "load_layout",
    "parse_layout",
    "parse_ref",
    "parse_series",
    "plot_run",
    "resolve_layout",
]
