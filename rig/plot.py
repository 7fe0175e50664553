"""Plot a run log: stacked panels of signals over a shared time axis, written as a PNG.

    rig plot LOG [-o OUT.png] [--layout NAME] [--signal M.S ...] [--node n.port ...] [--from S] [--to S]

What is plotted comes from the MCAP log alone: decoded CAN signals (``/signals/<Message>``,
named ``Message.Signal``) and node values (``/nodes/<node>``, named ``node:node.port``). Units
come from the DBC and the config the rig attached to the log (the DBC's signal units; a node's
port units from its model class, for the rig's registered models only, or its profile
parameters), else from the port name's suffix (``_rpm``, ``_nm``, ``_mps3`` ...).

A *spec* is either the name of a built-in layout (:data:`LAYOUTS`) or a comma-separated list
of series (``ECM_Engine.Eng_Speed,node:powertrain.jerk_mps3``; ``signal:M.S``, ``/signals/M.S``
and ``/nodes/n.port`` are accepted too) drawn one panel per unit. Without a spec the layout is
picked from the run name in the log's ``run`` metadata (``fhev_*`` -> ``fhev_engine_start``,
``emfs_*`` -> ``emfs_fuel``).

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

import math
import sys
from array import array
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

from rig.errors import ConfigError, LogError, RigError
from rig.log.reader import iter_messages, read_attachments, read_info
from rig.log.schemas import TOPIC_NODES_PREFIX, TOPIC_SIGNALS_PREFIX

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

PathLike = str | Path

INSTALL_HINT: Final = "pip install 'hil-rig[plot]'"
PANEL_HEIGHT_IN: Final = 1.9
FIG_WIDTH_IN: Final = 11.0
DPI: Final = 100


class PlotDependencyError(RigError, ImportError):
    """matplotlib is not installed."""


# ---------------------------------------------------------------------- specs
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


LAYOUTS: Final[dict[str, tuple[Panel, ...]]] = {
    # seed 000 Fig. 11: the engine start of the FHEV (mode switch electric drive -> hybrid)
    "fhev_engine_start": (
        Panel(
            "Speeds",
            "speed",
            (
                Series("ECM_Engine.Eng_Speed|node:powertrain.engine_speed_rpm", "engine"),
                Series("ISG_Feedback.ISG_SpeedActual|node:powertrain.isg_speed_rpm", "ISG"),
                Series("RIG_Vehicle.Veh_Speed|node:powertrain.vehicle_speed_kmh", "vehicle"),
            ),
        ),
        Panel(
            "Torques",
            "torque",
            (
                Series("ECM_Engine.Eng_Torque|node:powertrain.engine_torque_nm", "engine"),
                Series("ISG_Feedback.ISG_TorqueActual|node:powertrain.isg_torque_nm", "ISG"),
                Series("node:powertrain.clutch_torque_nm", "clutch"),
                Series("RIG_Driver.Drv_TorqueRequest|node:driver.torque_nm", "driver request"),
            ),
        ),
        Panel(
            "Clutch actuator",
            "pressure / displacement",
            (
                Series(
                    "HSV_ClutchFeedback.Clutch_Pressure|node:powertrain.clutch_pressure_bar",
                    "clutch pressure",
                ),
                Series(
                    "HSV_ClutchFeedback.Clutch_PistonPosition|node:powertrain.piston_position_mm",
                    "piston displacement",
                ),
            ),
        ),
        Panel("Vehicle jerk", "jerk", (Series("node:powertrain.jerk_mps3", "vehicle jerk"),)),
        Panel(
            "Start sequence",
            "state",
            (
                Series("VCU_Status.VCU_StartPhase", "VCU start phase", step=True, optional=True),
                Series("ECM_Engine.Eng_State", "engine state", step=True, optional=True),
            ),
        ),
    ),
    # seed 003: the DECU fuel-flow loop against the fuel metering system
    "emfs_fuel": (
        Panel(
            "Power lever",
            "angle",
            (Series("RIG_Operator.PowerLeverAngle|node:operator.pla_deg", "power lever angle"),),
        ),
        Panel(
            "Fuel flow",
            "fuel flow",
            (
                Series("DECU_Status.FuelFlowDemand|node:decu.demand_pph", "demand (DECU)"),
                Series("EMFS_Fuel.FuelFlow|node:fms.flow_pph", "flow (FMS)"),
            ),
        ),
        Panel(
            "Fuel metering command",
            "voltage",
            (Series("DECU_FuelCmd.FuelMeterCmd|node:decu.command_v", "FMS command"),),
        ),
    ),
}

#: run-name prefix -> layout, for logs plotted without a spec
AUTO_LAYOUTS: Final = (("fhev_", "fhev_engine_start"), ("emfs_", "emfs_fuel"))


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


def _parse_list(items: Iterable[str]) -> tuple[Panel, ...]:
    series = [Series(part.strip()) for item in items for part in item.split(",") if part.strip()]
    if not series:
        raise ConfigError("no series given to plot")
    for s in series:
        parse_ref(s.ref)  # one-line error now rather than a missing note later
    return (Panel("", "", tuple(series)),)  # split by unit once the units are known


def resolve_spec(
    spec: str | None, run_name: str = "", where: str = ""
) -> tuple[str, tuple[Panel, ...]]:
    """(name, panels) of a layout name or a series list; None picks the layout by run name.

    ``where`` (the log) prefixes the error when no layout fits the run name.
    """
    if spec is None or not spec.strip():
        for prefix, layout in AUTO_LAYOUTS:
            if run_name.startswith(prefix):
                return layout, LAYOUTS[layout]
        run_txt = f'run "{run_name}"' if run_name else "a run without a name in its metadata"
        raise LogError(
            f"{where + ': ' if where else ''}no plot layout for {run_txt}; choose a layout "
            f"({', '.join(LAYOUTS)}) or list signals/nodes"
        )
    spec = spec.strip()
    if spec in LAYOUTS:
        return spec, LAYOUTS[spec]
    if not any(c in spec for c in ".,:/"):  # a bare word: meant as a layout name
        raise ConfigError(f'unknown plot layout "{spec}" (layouts: {", ".join(LAYOUTS)})')
    return "", _parse_list([spec])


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


def _load_meta(attachments: Mapping[str, bytes]) -> _Meta:
    meta = _Meta()
    for name, data in attachments.items():
        if name.lower().endswith(".dbc"):
            _dbc_meta(meta, data)
    for name, data in attachments.items():
        if name.lower().endswith((".yaml", ".yml")):
            _config_meta(meta, data)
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


def _config_meta(meta: _Meta, data: bytes) -> None:
    import yaml

    try:
        doc = yaml.safe_load(data)
    except yaml.YAMLError:
        return
    nodes = doc.get("nodes") if isinstance(doc, dict) else None
    if not isinstance(nodes, dict):
        return
    for node, ndoc in nodes.items():
        if not isinstance(ndoc, dict):
            continue
        params = ndoc.get("params")
        outs = params.get("outputs") if isinstance(params, dict) else None
        if ndoc.get("model") == "profile" and isinstance(outs, dict):
            for port, pdoc in outs.items():
                if isinstance(pdoc, dict) and "unit" in pdoc:
                    meta.node_units[(str(node), str(port))] = _norm_unit(str(pdoc["unit"]))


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
    """A drawn figure (matplotlib ``Figure``, Agg canvas) and what is on it."""

    figure: Figure
    layout: str
    panels: list[PanelResult]
    missing: list[str]
    problems: list[str]
    size_px: tuple[int, int]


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


def build_plot(
    log_path: PathLike,
    *,
    spec: str | None = None,
    t_from: float | None = None,
    t_to: float | None = None,
    title: str | None = None,
) -> Plot:
    """Read the log and draw the figure (not saved); see the module docstring."""
    name = str(log_path)
    if t_from is not None and t_to is not None and t_to <= t_from:
        raise ConfigError(f"time window {t_from:g} .. {t_to:g} s is empty")
    info = read_info(log_path)
    run = info.metadata.get("run", {})
    run_name = run.get("name", "")
    layout, panels = resolve_spec(spec, run_name, name)
    if info.start_ns is None:
        raise LogError(f"{name}: no messages in the log, nothing to plot")
    present_topics = {c.topic for c in info.channels if c.count > 0}
    problems: list[str] = []
    attachments = read_attachments(log_path, problems=problems)
    meta = _load_meta(attachments)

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
    if not layout:  # a series list: one panel per unit, in order of first appearance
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
        what = f'layout "{layout}"' if layout else "the series"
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
        layout=layout,
        panels=[pr for pr, _ in results],
        missing=figure_missing,
        problems=problems,
        size_px=(int(w), int(h)),
    )


def _save(plot: Plot, out_png: PathLike) -> Path:
    out = Path(out_png)
    try:
        if out.parent and not out.parent.exists():
            out.parent.mkdir(parents=True, exist_ok=True)
        plot.figure.savefig(out, format="png", dpi=DPI)
    except (OSError, ValueError) as exc:  # ValueError: e.g. a NUL byte in the path
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise LogError(f"{out}: cannot write plot: {reason}") from None
    return out


def plot_run(
    log_path: PathLike,
    out_png: PathLike,
    *,
    spec: str | None = None,
    t_from: float | None = None,
    t_to: float | None = None,
    title: str | None = None,
) -> Path:
    """Plot a run log into a PNG and return its path.

    ``spec``: a layout name (:data:`LAYOUTS`) or a comma-separated series list
    (``Message.Signal``, ``node:node.port``); None picks the layout from the run name.
    ``t_from``/``t_to``: window in seconds from the log start. Raises LogError (log
    unreadable, nothing to plot), ConfigError (bad spec) or PlotDependencyError.
    """
    plot = build_plot(log_path, spec=spec, t_from=t_from, t_to=t_to, title=title)
    try:
        return _save(plot, out_png)
    finally:
        plot.figure.clear()


def main_plot(
    path: str,
    out: str | None,
    spec: str | None,
    signals: list[str] | None,
    nodes: list[str] | None,
    t_from: float | None,
    t_to: float | None,
) -> int:
    """``rig plot LOG [-o OUT.png] [--layout NAME] [--signal M.S ...] [--node n.port ...]``.

    OUT defaults to LOG with the suffix ``.png``. Exit code 0 = written, 1 = written but the
    log is damaged (a warning line per problem on stderr), 2 = error (one line on stderr).
    """
    items = list(signals or [])
    items += [
        n if n.startswith(("node:", TOPIC_NODES_PREFIX)) else f"node:{n}" for n in nodes or []
    ]
    try:
        if spec and items:
            raise ConfigError("give a plot layout or --signal/--node series, not both")
        if items:
            _parse_list(items)
        target = Path(out) if out is not None else Path(path).with_suffix(".png")
        if target.exists() and Path(path).exists() and target.samefile(path):
            raise LogError(f"{path}: output would overwrite the log")
        plot = build_plot(path, spec=",".join(items) if items else spec, t_from=t_from, t_to=t_to)
        try:
            written = _save(plot, target)
        finally:
            plot.figure.clear()
    except RigError as exc:
        print(f"rig plot: {exc}", file=sys.stderr)
        return 2
    n_lines = sum(len(p.lines) for p in plot.panels)
    w, h = plot.size_px
    what = f"layout {plot.layout}" if plot.layout else "series list"
    print(f"wrote {written} ({what}: {len(plot.panels)} panels, {n_lines} series, {w}x{h} px)")
    for m in plot.missing:
        print(f"rig plot: note: not in log: {m}", file=sys.stderr)
    for problem in plot.problems:
        print(f"rig plot: warning: {problem}", file=sys.stderr)
    return 1 if plot.problems else 0


__all__ = [
    "AUTO_LAYOUTS",
    "LAYOUTS",
    "Line",
    "Panel",
    "PanelResult",
    "Plot",
    "PlotDependencyError",
    "Series",
    "build_plot",
    "main_plot",
    "parse_ref",
    "plot_run",
    "resolve_spec",
]
