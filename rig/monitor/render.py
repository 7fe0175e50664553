"""A :class:`rig.monitor.state.Screen` as Rich renderables: what the Textual app shows in its panes and
``rig monitor --once`` prints. Every text from a source goes in as ``rich.text.Text`` (never markup),
so a name like ``[red]`` is shown as it is.
"""

from __future__ import annotations

from rich.console import Group, RenderableType
from rich.table import Table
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


def render_messages(screen: Screen) -> Table:
    """The messages table: rate vs the DBC's, count, statuses, values with units."""
    table = Table(expand=True, box=None, padding=(0, 1), header_style="bold", show_edge=False)
    table.add_column("Message", no_wrap=True, max_width=28)
    table.add_column("ID", no_wrap=True, justify="right")
    table.add_column("Hz", no_wrap=True, justify="right")
    table.add_column("DBC Hz", no_wrap=True, justify="right")
    table.add_column("Count", no_wrap=True, justify="right")
    table.add_column("Bad", no_wrap=True, justify="right")
    table.add_column("E2E", no_wrap=True)
    table.add_column("Timeout", no_wrap=True)
    table.add_column("Values", ratio=1, overflow="fold")
    for row in screen.messages:
        values = Text()
        for i, v in enumerate(row.values):
            if i:
                values.append("  ")
            values.append(v.name, style="dim")
            values.append("=")
            values.append(v.text)
        table.add_row(
            Text(row.name, style="bold"),
            Text("" if row.frame_id is None else f"0x{row.frame_id:X}"),
            cell_text(row.rate),
            Text("" if row.cycle_ms is None else f"{1000 / row.cycle_ms:.1f}"),
            Text(str(row.count)),
            Text(str(row.bad), style="yellow" if row.bad else ""),
            cell_text(row.e2e),
            cell_text(row.timeout),
            values,
        )
    return table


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
        late = Text(f"cycles {s.cycles}  lateness p99 {s.lateness_p99_us:.1f} us (worst {s.worst_p99_us:.1f})  ")
        late.append(f"overruns {s.overruns}", style="yellow" if s.overruns else "")
        late.append("  ")
        late.append(f"E2E errors {s.e2e_errors}", style="bold red" if s.e2e_errors else "")
        late.append("  ")
        late.append(f"timeouts {s.timeouts}", style="bold red" if s.timeouts else "")
        late.append(f"  frames in {s.frames_in} out {s.frames_out}" + ("  (final)" if s.final else ""))
        parts.append(late)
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


def render_screen(screen: Screen, *, events: int = 20) -> RenderableType:
    """Everything, one pane after the other (``--once``)."""
    return Group(render_header(screen), Text(""), render_messages(screen), Text(""),
                 Text("Nodes", style="bold"), render_nodes(screen), Text(""),
                 Text("Loop", style="bold"), render_stats(screen), Text(""),
                 Text("Events", style="bold"), render_events(screen, events))
