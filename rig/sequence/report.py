"""The HTML test report: one self-contained file from case records (and the signals they ran on).

:func:`write_report` writes ONE HTML file that needs nothing else: the CSS is inline, plots are
PNG ``data:`` URIs, there is no script and no external URL (a ``Content-Security-Policy`` meta
tag forbids the browser to load anything but embedded images), so it can be mailed, archived as a
CI artifact or opened from disk. It holds, top to bottom:

- the title, the overall verdict (:func:`rig.sequence.verdict.combine` of the cases) and how many
  cases had each verdict;
- the summary table: case id, parameters, tags, verdict (coloured), duration, steps, failed
  measurements; each row links to its case;
- per case: its parameters, tags, time window and error; the steps (index, name, kind, attempt,
  verdict, start, end, duration, message); the measurements (name, step, value, unit, limits,
  verdict, window, message); and a plot of the case's signals, one panel per unit, with each
  step's start as a dotted vertical line labelled with its index and the steps that did not pass
  shaded in their verdict's colour.

Signals come as ``series``: per case id, signal name (``"Msg.Sig"``, ``"node:n.port"``, as the
steps name them) -> :class:`SeriesData`, on the records' time base (the loop's schedule time, in
seconds); each case's plot shows its window [``t_start_ns``, ``t_end_ns``]. A case without series
gets no plot. Times in the tables are that schedule time [s].

matplotlib is an optional dependency (``pip install 'hil-rig[plot]'``), imported only when a
plot is drawn and rendered with the Agg canvas (no display, the pyplot backend left alone);
without it the report is complete except for the plots, and says so at the top.
"""

from __future__ import annotations

import base64
import contextlib
import html
import io
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from rig.errors import RigError
from rig.sequence.records import NO_STEP, CaseRecord, MeasurementRecord, StepRecord
from rig.sequence.verdict import Verdict, combine

INSTALL_HINT: Final = "pip install 'hil-rig[plot]'"
FIG_WIDTH_IN: Final = 11.8
PANEL_HEIGHT_IN: Final = 1.9
DPI: Final = 100

VERDICT_COLOURS: Final[Mapping[Verdict, str]] = {
    Verdict.PASS: "#1a7f37",
    Verdict.FAIL: "#cf222e",
    Verdict.ERROR: "#bc4c00",
    Verdict.ABORTED: "#8250df",
    Verdict.INCONCLUSIVE: "#9a6700",
    Verdict.SKIPPED: "#6e7781",
}
"""Badge colour of each verdict (white text on it), also the shading of its steps in the plots."""

_ORDER: Final = (
    Verdict.PASS,
    Verdict.FAIL,
    Verdict.ERROR,
    Verdict.ABORTED,
    Verdict.INCONCLUSIVE,
    Verdict.SKIPPED,
)
_NOT_TEXT: Final = re.compile("[^\t\n\r\x20-\x7e\xa0-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


class ReportError(RigError, OSError):
    """A report (this HTML file, or a JUnit XML file) cannot be written."""


@dataclass(frozen=True)
class SeriesData:
    """One signal over time: ``t_s`` [s, schedule time] and ``values`` [``unit``], equally long."""

    t_s: Sequence[float]
    values: Sequence[float]
    unit: str = ""

    def __post_init__(self) -> None:
        if len(self.t_s) != len(self.values):
            raise ValueError(
                f"SeriesData: {len(self.t_s)} times but {len(self.values)} values; they must be equally many"
            )


# ---------------------------------------------------------------------- text
def _text(text: str) -> str:
    """``text`` HTML-escaped, characters HTML cannot show (controls, lone surrogates) as escapes."""
    clean = _NOT_TEXT.sub(
        lambda m: f"\\x{ord(m[0]):02x}" if ord(m[0]) < 0x100 else f"\\u{ord(m[0]):04x}", text
    )
    return html.escape(clean, quote=True)


def _num(value: float) -> str:
    return f"{value:.6g}" if math.isfinite(value) else "—"


def _s(ns: int) -> str:
    return f"{ns / 1e9:.3f}"


def _badge(verdict: Verdict) -> str:
    return f'<span class="badge v-{verdict.value}">{verdict.value.upper()}</span>'


def _params(params: Mapping[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items())


# ---------------------------------------------------------------------- plots
def _matplotlib() -> tuple[Any, Any] | None:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        return None
    return Figure, FigureCanvasAgg


@dataclass(frozen=True)
class _Line:
    name: str
    unit: str
    t: list[float]
    v: list[float]


def _window(case: CaseRecord, series: Mapping[str, SeriesData]) -> tuple[list[_Line], list[str]]:
    """The samples of each series inside the case's window, and the names of those with none."""
    t0, t1 = case.t_start_ns / 1e9, case.t_end_ns / 1e9
    margin = max((t1 - t0) * 0.01, 1e-9)
    lines: list[_Line] = []
    empty: list[str] = []
    for name, data in series.items():
        pairs = [
            (t, v)
            for t, v in zip(data.t_s, data.values, strict=True)
            if t0 - margin <= t <= t1 + margin
        ]
        if pairs:
            lines.append(_Line(name, data.unit, [p[0] for p in pairs], [p[1] for p in pairs]))
        else:
            empty.append(name)
    return lines, empty


def _plot_png(case: CaseRecord, lines: Sequence[_Line], mpl: tuple[Any, Any]) -> bytes:
    """The case's signals, one panel per unit, step boundaries and non-passing steps marked."""
    figure_cls, canvas_cls = mpl
    units: dict[str, list[_Line]] = {}
    for line in lines:
        units.setdefault(line.unit, []).append(line)
    n = len(units)
    fig = figure_cls(
        figsize=(FIG_WIDTH_IN, PANEL_HEIGHT_IN * n + 0.7), dpi=DPI, layout="constrained"
    )
    canvas_cls(fig)
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    t0, t1 = case.t_start_ns / 1e9, case.t_end_ns / 1e9
    starts = sorted({s.t_start_ns for s in case.steps})
    colour_i = 0
    for ax, (unit, group) in zip(axes, units.items(), strict=True):
        for s in case.steps:
            if s.verdict is not Verdict.PASS and s.t_end_ns > s.t_start_ns:
                ax.axvspan(
                    s.t_start_ns / 1e9,
                    s.t_end_ns / 1e9,
                    color=VERDICT_COLOURS[s.verdict],
                    alpha=0.12,
                    lw=0,
                )
        for t_ns in [*starts, case.t_end_ns]:
            ax.axvline(t_ns / 1e9, color="#8c959f", lw=0.8, ls=":", zorder=1)
        for line in group:
            ax.plot(line.t, line.v, lw=1.2, color=f"C{colour_i % 10}", label=line.name, zorder=3)
            colour_i += 1
        ax.set_ylabel(f"[{unit}]" if unit else "[-]", fontsize=9)
        ax.grid(True, color="#d0d7de", lw=0.5, alpha=0.7)
        ax.tick_params(labelsize=8)
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, frameon=False)
        for spine in ("top", "right"):
            ax.spines[spine].set_visible(False)
    if t1 > t0:
        axes[0].set_xlim(t0, t1)
    top = axes[0]
    labels: dict[int, list[str]] = {}
    for s in case.steps:
        indices = labels.setdefault(s.t_start_ns, [])
        if str(s.index) not in indices:
            indices.append(str(s.index))
    last_x = -math.inf
    min_gap = (t1 - t0) * 0.02
    for t_ns, indices in sorted(labels.items()):
        x = t_ns / 1e9
        if x - last_x < min_gap:
            continue
        last_x = x
        top.text(
            x,
            1.01,
            ",".join(indices),
            transform=top.get_xaxis_transform(),
            fontsize=7,
            color="#57606a",
            ha="center",
            va="bottom",
        )
    axes[-1].set_xlabel(
        "schedule time [s]   (dotted: step starts, labelled with the step index)", fontsize=9
    )
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    return buf.getvalue()


# ---------------------------------------------------------------------- HTML
_CSS: Final = (
    """
*{box-sizing:border-box}
body{font-family:system-ui,-apple-system,"Segoe UI","DejaVu Sans",Arial,sans-serif;color:#1f2328;
 background:#fff;margin:0;padding:24px 32px;font-size:14px;line-height:1.45}
main{max-width:1240px;margin:0 auto}
h1{font-size:24px;margin:0 0 4px}
h2{font-size:18px;margin:0;display:flex;gap:10px;align-items:center;flex-wrap:wrap}
h3{font-size:14px;margin:18px 0 6px;color:#57606a;text-transform:uppercase;letter-spacing:.04em}
.sub{color:#57606a;margin:0 0 16px}
.overall{display:flex;gap:14px;align-items:center;margin:14px 0 18px;flex-wrap:wrap}
.overall .badge{font-size:18px;padding:6px 16px}
.chip{border:1px solid #d0d7de;border-radius:999px;padding:2px 10px;color:#1f2328;white-space:nowrap}
.chip b{font-variant-numeric:tabular-nums}
.badge{display:inline-block;min-width:86px;text-align:center;padding:2px 8px;border-radius:4px;
 color:#fff;font-weight:600;font-size:12px;letter-spacing:.05em}
"""
    + "".join(f".v-{v.value}{{background:{c}}}\n" for v, c in VERDICT_COLOURS.items())
    + """
table{border-collapse:collapse;width:100%;margin:4px 0 8px;font-size:13px}
th,td{border-bottom:1px solid #d8dee4;padding:5px 8px;text-align:left;vertical-align:top}
th{background:#f6f8fa;font-weight:600;border-top:1px solid #d8dee4;white-space:nowrap}
td.num,th.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
td.mono{font-family:ui-monospace,"DejaVu Sans Mono",Menlo,Consolas,monospace;font-size:12.5px}
td.verdict{white-space:nowrap;width:1%}
tr.bad td{background:#fff8f8}
a{color:#0969da;text-decoration:none}
a:hover{text-decoration:underline}
section.case{border:1px solid #d0d7de;border-radius:6px;padding:16px 20px;margin:22px 0}
dl.meta{display:grid;grid-template-columns:max-content 1fr;gap:2px 16px;margin:10px 0 0}
dl.meta dt{color:#57606a}
dl.meta dd{margin:0}
.error{background:#fff1e5;border-left:4px solid #bc4c00;padding:8px 12px;margin:12px 0;
 font-family:ui-monospace,"DejaVu Sans Mono",monospace;font-size:12.5px;white-space:pre-wrap}
.note{color:#57606a;font-style:italic}
.notice{background:#fff8c5;border:1px solid #d4a72c;border-radius:6px;padding:8px 12px;margin:10px 0}
img.plot{display:block;width:100%;max-width:1200px;height:auto;border:1px solid #d8dee4;border-radius:4px}
.top{float:right;font-size:12px}
footer{color:#57606a;font-size:12px;margin-top:28px;border-top:1px solid #d8dee4;padding-top:8px}
@media print{body{padding:0}section.case{break-inside:avoid-page}}
"""
)

_BAD: Final = frozenset({Verdict.FAIL, Verdict.ERROR, Verdict.ABORTED, Verdict.INCONCLUSIVE})


def _row(verdict: Verdict) -> str:
    return ' class="bad"' if verdict in _BAD else ""


def _summary(cases: Sequence[CaseRecord]) -> list[str]:
    out = [
        '<table class="summary"><thead><tr><th class="num">#</th><th>case</th><th>parameters</th>'
        '<th>tags</th><th>verdict</th><th class="num">duration [s]</th><th class="num">steps</th>'
        '<th class="num">failed / measurements</th></tr></thead><tbody>'
    ]
    for i, case in enumerate(cases, 1):
        failed = sum(1 for m in case.measurements if m.verdict in _BAD)
        out.append(
            f"<tr{_row(case.verdict)}>"
            f'<td class="num">{i}</td>'
            f'<td><a href="#case-{i}">{_text(case.id)}</a></td><td>{_text(_params(case.params))}</td>'
            f'<td>{_text(", ".join(case.tags))}</td><td class="verdict">{_badge(case.verdict)}</td>'
            f'<td class="num">{case.duration_s:.3f}</td><td class="num">{len(case.steps)}</td>'
            f'<td class="num">{failed} / {len(case.measurements)}</td></tr>'
        )
    out.append("</tbody></table>")
    return out


def _steps_table(steps: Sequence[StepRecord]) -> list[str]:
    if not steps:
        return ['<p class="note">no steps</p>']
    out = [
        '<table class="steps"><thead><tr><th class="num">#</th><th>step</th><th>kind</th>'
        '<th class="num">attempt</th><th>verdict</th><th class="num">start [s]</th>'
        '<th class="num">end [s]</th><th class="num">duration [s]</th><th>message</th></tr></thead><tbody>'
    ]
    for s in steps:
        out.append(
            f"<tr{_row(s.verdict)}>"
            f'<td class="num">{s.index}</td>'
            f'<td>{_text(s.name)}</td><td>{_text(s.kind)}</td><td class="num">{s.attempt}</td>'
            f'<td class="verdict">{_badge(s.verdict)}</td><td class="num">{_s(s.t_start_ns)}</td>'
            f'<td class="num">{_s(s.t_end_ns)}</td><td class="num">{s.duration_s:.3f}</td>'
            f"<td>{_text(s.message)}</td></tr>"
        )
    out.append("</tbody></table>")
    return out


def _measurements_table(
    measurements: Sequence[MeasurementRecord], steps: Sequence[StepRecord]
) -> list[str]:
    if not measurements:
        return ['<p class="note">no measurements</p>']
    names = {s.index: s.name for s in steps}
    out = [
        '<table class="measurements"><thead><tr><th>measurement</th><th>step</th>'
        '<th class="num">value</th><th>unit</th><th>limits</th><th>verdict</th>'
        '<th class="num">window [s]</th><th>message</th></tr></thead><tbody>'
    ]
    for m in measurements:
        step = "case" if m.step == NO_STEP else f"{m.step} {names.get(m.step, '')}".strip()
        window = (
            _s(m.t_start_ns)
            if m.t_start_ns == m.t_end_ns
            else f"{_s(m.t_start_ns)} – {_s(m.t_end_ns)}"
        )
        out.append(
            f"<tr{_row(m.verdict)}>"
            f"<td>{_text(m.name)}</td>"
            f'<td>{_text(step)}</td><td class="num mono">{_num(m.value)}</td><td>{_text(m.unit)}</td>'
            f'<td class="mono">{_text(m.limits) if m.limits else "<span class=note>recorded</span>"}</td>'
            f'<td class="verdict">{_badge(m.verdict)}</td><td class="num">{window}</td>'
            f"<td>{_text(m.message)}</td></tr>"
        )
    out.append("</tbody></table>")
    return out


def _signals(
    case: CaseRecord, series: Mapping[str, SeriesData] | None, mpl: tuple[Any, Any] | None
) -> list[str]:
    if not series:
        return ['<p class="note">no signals were recorded for this case</p>']
    if mpl is None:
        return [f'<p class="note">no plot: matplotlib is not installed ({_text(INSTALL_HINT)})</p>']
    lines, empty = _window(case, series)
    out: list[str] = []
    if lines:
        png = base64.b64encode(_plot_png(case, lines, mpl)).decode("ascii")
        names = ", ".join(line.name for line in lines)
        out.append(
            f'<img class="plot" alt="{_text("signals: " + names)}" src="data:image/png;base64,{png}">'
        )
    if empty:
        out.append(f'<p class="note">no samples in the case window: {_text(", ".join(empty))}</p>')
    return out


def _case_section(
    i: int, case: CaseRecord, series: Mapping[str, SeriesData] | None, mpl: tuple[Any, Any] | None
) -> list[str]:
    out = [
        f'<section class="case" id="case-{i}"><a class="top" href="#summary">↑ summary</a>',
        f"<h2>{_badge(case.verdict)} <span>{_text(case.id)}</span></h2>",
        '<dl class="meta">',
        f"<dt>sequence</dt><dd>{_text(case.name)}</dd>",
    ]
    if case.params:
        out.append(f"<dt>parameters</dt><dd>{_text(_params(case.params))}</dd>")
    if case.tags:
        out.append(f"<dt>tags</dt><dd>{_text(', '.join(case.tags))}</dd>")
    out.append(
        f"<dt>time</dt><dd>{_s(case.t_start_ns)} – {_s(case.t_end_ns)} s "
        f"({case.duration_s:.3f} s)</dd></dl>"
    )
    if case.error:
        out.append(f'<div class="error">{_text(case.error)}</div>')
    out.append("<h3>Steps</h3>")
    out += _steps_table(case.steps)
    out.append("<h3>Measurements</h3>")
    out += _measurements_table(case.measurements, case.steps)
    out.append("<h3>Signals</h3>")
    out += _signals(case, series, mpl)
    out.append("</section>")
    return out


def report_html(
    cases: Sequence[CaseRecord],
    *,
    title: str,
    series: Mapping[str, Mapping[str, SeriesData]] | None = None,
) -> str:
    """The report of ``cases`` as one HTML document (see the module docstring)."""
    mpl = _matplotlib() if series else None
    overall = combine(c.verdict for c in cases)
    counts = {v: sum(1 for c in cases if c.verdict is v) for v in _ORDER}
    total_s = sum(c.duration_s for c in cases)
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta http-equiv="Content-Security-Policy" content="default-src \'none\'; img-src data:; '
        "style-src 'unsafe-inline'\">",
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_text(title)}</title><style>{_CSS}</style></head><body><main>",
        f"<h1>{_text(title)}</h1>",
        f'<p class="sub">{len(cases)} case{"" if len(cases) == 1 else "s"}, {total_s:.3f} s of schedule time</p>',
        f'<div class="overall">{_badge(overall)}',
    ]
    out += [f'<span class="chip">{v.value} <b>{n}</b></span>' for v, n in counts.items() if n]
    out.append("</div>")
    if series and mpl is None:
        out.append(
            f'<p class="notice">Plots are left out: matplotlib is not installed ({_text(INSTALL_HINT)}).</p>'
        )
    out.append('<h3 id="summary">Summary</h3>')
    out += _summary(cases)
    for i, case in enumerate(cases, 1):
        out += _case_section(i, case, series.get(case.id) if series else None, mpl)
    out.append(
        "<footer>hil-rig test report · self-contained: no scripts, no external resources</footer>"
    )
    out.append("</main></body></html>")
    return "\n".join(out) + "\n"


def write_report(
    cases: Sequence[CaseRecord],
    path: str | Path,
    *,
    title: str,
    series: Mapping[str, Mapping[str, SeriesData]] | None = None,
) -> Path:
    """Write the HTML report of ``cases`` to ``path`` (whole or not at all) and return the path.

    ``series`` maps a case id to that case's signals (name -> :class:`SeriesData`); a file that
    cannot be written is one :class:`ReportError` line naming it.
    """
    out = Path(path)
    text = report_html(cases, title=title, series=series)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, out)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise ReportError(f'cannot write HTML report "{out}": {exc.strerror or exc}') from None
    return out


__all__ = ["VERDICT_COLOURS", "ReportError", "SeriesData", "report_html", "write_report"]
