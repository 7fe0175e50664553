"""A :class:`rig.monitor.state.Screen` as Rich renderables: what the Textual app shows in its panes and
``rig monitor --once`` prints. Every text from a source goes in as ``rich.text.Text`` (never markup),
so a name like ``[red]`` is shown as it is.
"""

from __future__ import annotations

from rich.console import Group, RenderableType
from rich.text import Text

from rig.monitor.state import Cell, Level, Screen

__all__ = ["LEVEL_STYLE", "cell_text", "render_events", "render_header", "render_messages", "render_nodes",
           "render_screen", "render_stats"]

#: colour of each level
LEVEL_STYLE = {Level.NONE: "", Level.OK: "green", Level.DEGRADED: "yellow", Level.BAD: "bold red"}


def cell_text(cell: Cell) -> Text:
    """A status cell in its colour."""
    return Text(cell.text, style=LEVEL_STYLE[cell.level])


def render_header(screen: Screen, *, frozen: bool = False, needle: str = "") -> Text:
    """One line: the source and run, its status, FROZEN, the filter, queue drops."""
    text = Text("rig monitor  ", style="bold")
    text.append(screen.run)
    text.append("  ")
    text.append_text(cell_text(screen.status))
    if frozen:
        text.append("  ")
        text.append(" FROZEN ", style="bold black on yellow")
    if needle:
        text.append("  filter: ")
        text.append(needle, style="bold cyan")
    if screen.dropped:
        text.append(f"  {screen.dropped} updates dropped", style="yellow")
    return text


#: the fixed columns of the messages table: title, width, right-aligned
_COLUMNS = (("ID", 6, True), ("Hz", 7, True), ("DBC Hz", 7, True), ("Count", 8, True), ("Bad", 5, True),
            ("E2E", 8, False), ("Timeout", 8, False))
_NAME_MAX = 28


def _fit(text: str, width: int, right: bool) -> str:
    text = text if len(text) <= width else text[: width - 1] + "…"
    return text.rjust(width) if right else text.ljust(width)


def render_messages(screen: Screen, width: int = 160) -> Text:
    """The messages table as lines of text ``width`` wide: rate vs the DBC's, count, statuses, values
    with units (wrapped under the Values column). Laid out by hand, not as a ``rich.table.Table``:
    at 10 redraws a second a Rich table of 30 messages cost Textual most of a CPU core."""
    name_w = min(_NAME_MAX, max([len("Message"), *(len(r.name) for r in screen.messages)]))
    values_x = name_w + 1 + sum(w + 1 for _t, w, _r in _COLUMNS)
    values_w = max(20, width - values_x)
    out = Text(no_wrap=True, overflow="crop")
    out.append(_fit("Message", name_w, False) + " " + "".join(_fit(t, w, r) + " " for t, w, r in _COLUMNS)
               + "Values", style="bold")
    indent = " " * values_x
    for row in screen.messages:
        out.append("\n")
        out.append(_fit(row.name, name_w, False), style="bold")
        out.append(" ")
        cells = (Cell("" if row.frame_id is None else f"0x{row.frame_id:X}"), row.rate,
                 Cell("" if row.cycle_ms is None else f"{1000 / row.cycle_ms:.1f}"), Cell(str(row.count)),
                 Cell(str(row.bad), Level.DEGRADED if row.bad else Level.NONE), row.e2e, row.timeout)
        for cell, (_t, w, right) in zip(cells, _COLUMNS, strict=True):
            out.append(_fit(cell.text, w, right), style=LEVEL_STYLE[cell.level])
            out.append(" ")
        used = 0
        for v in row.values:
            piece = len(v.name) + 1 + len(v.text)
            if used and used + 2 + piece > values_w:
                out.append("\n" + indent)
                used = 0
            elif used:
                out.append("  ")
                used += 2
            out.append(v.name, style="dim")
            out.append("=" + v.text)
            used += piece
    return out


def render_nodes(screen: Screen) -> RenderableType:
    """Node values, one line per node."""
    if not screen.nodes:
        return Text("no node values (a live stream's /nodes/<node>)", style="dim")
    lines = []
    for node in screen.nodes:
        line = Text(node.node, style="bold")
        for v in node.values:
            line.append("  ")
            line.append(v.name, style="dim")
            line.append("=")
            line.append(v.text)
        lines.append(line)
    return Group(*lines)


def render_stats(screen: Screen) -> RenderableType:
    """The loop statistics, or the bus source's traffic line."""
    parts: list[RenderableType] = []
    s = screen.stats
    if s is not None:
        parts.append(Text(f"cycles {s.cycles}" + ("  (final)" if s.final else "")
                          + f"  lateness p99 {s.lateness_p99_us:.1f} us (worst {s.worst_p99_us:.1f})"))
        errors = Text(f"overruns {s.overruns}", style="yellow" if s.overruns else "")
        errors.append("  ")
        errors.append(f"E2E errors {s.e2e_errors}", style="bold red" if s.e2e_errors else "")
        errors.append("  ")
        errors.append(f"timeouts {s.timeouts}", style="bold red" if s.timeouts else "")
        errors.append(f"  frames in {s.frames_in} out {s.frames_out}")
        parts.append(errors)
    if screen.traffic:
        parts.append(Text(screen.traffic))
    if not parts:
        parts.append(Text("no loop statistics yet", style="dim"))
    return Group(*parts)


def render_events(screen: Screen, lines: int) -> RenderableType:
    """The last ``lines`` events, newest at the bottom."""
    shown = screen.events[-lines:] if lines > 0 else ()
    if not shown:
        return Text("no events", style="dim")
    out = []
    for e in shown:
        line = Text(f"{e.kind:<12} ", style=LEVEL_STYLE[e.level] or "dim")
        line.append(e.text)
        out.append(line)
    return Group(*out)


def render_screen(screen: Screen, *, events: int = 20, width: int = 160) -> RenderableType:
    """Everything, one pane after the other (``--once``)."""
    return Group(render_header(screen), Text(""), render_messages(screen, width), Text(""),
                 Text("Nodes", style="bold"), render_nodes(screen), Text(""),
                 Text("Loop", style="bold"), render_stats(screen), Text(""),
                 Text("Events", style="bold"), render_events(screen, events))
