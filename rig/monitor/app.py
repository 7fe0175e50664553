"""``rig monitor``'s terminal screen (Textual): the messages, node values, loop statistics, events.

Every :data:`REFRESH_S` (0.1 s) a timer drains the source's queue (at most :data:`DRAIN_MAX`
updates a tick: a backlog is worked off over the next ticks, the screen never waits on it) into
the :class:`rig.monitor.state.MonitorState` and, unless frozen, redraws: at most 10 redraws a
second whatever the frame rate. Keys: ``/`` or ``f`` filter by message / signal / node / port name
(Enter keeps it, Escape clears it), ``space`` freezes the view (the data keep being consumed; the
header says FROZEN), ``c`` clears the counters, ``q`` quits (exit 0), Ctrl-C ends with 130.
"""

from __future__ import annotations

import time
from typing import ClassVar

from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, VerticalScroll
from textual.widgets import Footer, Input, Static

from rig.monitor.render import (
    render_events,
    render_header,
    render_messages,
    render_nodes,
    render_stats,
)
from rig.monitor.source import Source
from rig.monitor.state import MonitorState

__all__ = ["DRAIN_MAX", "EXIT_INTERRUPTED", "REFRESH_S", "MonitorApp"]

#: the timer's period [s]: drain, then redraw
REFRESH_S = 0.1
#: updates taken from the queue a tick at most
DRAIN_MAX = 20_000
#: exit code of Ctrl-C (and SIGINT)
EXIT_INTERRUPTED = 130


class MonitorApp(App[int]):
    """The monitor screen over one started :class:`~rig.monitor.source.Source`."""

    CSS = """
    #header { height: 1; background: $boost; }
    #messages { height: 1fr; border: round $primary; }
    #lower { height: 9; }
    #nodes { width: 1fr; height: 100%; border: round $primary; }
    #stats { width: 1fr; height: 100%; border: round $primary; }
    #events { height: 12; border: round $primary; }
    #filter { dock: bottom; display: none; }
    #filter.shown { display: block; }
    """

    ENABLE_COMMAND_PALETTE = False

    BINDINGS: ClassVar[list[Binding | tuple[str, str] | tuple[str, str, str]]] = [
        Binding("q", "quit_monitor", "Quit"),
        Binding("space", "freeze", "Freeze"),
        Binding("slash", "filter", "Filter", key_display="/"),
        Binding("f", "filter", "Filter", show=False),
        Binding("c", "clear", "Clear counters"),
        Binding("ctrl+c", "interrupt", "Interrupt", show=False, priority=True),
    ]

    def __init__(self, source: Source, state: MonitorState | None = None) -> None:
        super().__init__()
        self.source = source
        self.state = state if state is not None else MonitorState(source.description)
        self.frozen = False
        self.needle = ""
        #: redraws done and the time they took [ns] (what the bench reads)
        self.redraws = 0
        self.redraw_ns = 0
        self.drained = 0
        self._table_lines = -1

    def compose(self) -> ComposeResult:
        yield Static(id="header")
        with VerticalScroll(id="messages"):
            yield Static(id="table")
        with Horizontal(id="lower"):
            yield Static(id="nodes")
            yield Static(id="stats")
        yield Static(id="events")
        yield Input(placeholder="filter: part of a message, signal, node or port name", id="filter")
        yield Footer()

    def on_mount(self) -> None:
        self.title = "rig monitor"
        self.query_one("#messages").border_title = "Messages"
        self.query_one("#nodes").border_title = "Nodes"
        self.query_one("#stats").border_title = "Loop"
        self.query_one("#events").border_title = "Events"
        self.set_interval(REFRESH_S, self.tick)
        self.tick()

    # ------------------------------------------------------------------ the timer
    def tick(self) -> None:
        """Drain the queue (bounded), then redraw unless frozen (the header always)."""
        updates = self.source.updates.drain(DRAIN_MAX)
        self.state.apply_all(updates)
        self.drained += len(updates)
        self.state.dropped = self.source.updates.dropped
        self.redraw()

    def redraw(self) -> None:
        start = time.perf_counter_ns()
        screen = self.state.screen(self.needle)
        header = render_header(screen, frozen=self.frozen, needle=self.needle)
        self.query_one("#header", Static).update(header, layout=False)  # the panes have fixed heights
        if not self.frozen:
            table = self.query_one("#table", Static)
            text = render_messages(screen, max(60, table.size.width or self.size.width - 4))
            lines = text.plain.count("\n")
            table.update(text, layout=lines != self._table_lines)  # a new height needs a new layout
            self._table_lines = lines
            self.query_one("#nodes", Static).update(render_nodes(screen), layout=False)
            self.query_one("#stats", Static).update(render_stats(screen), layout=False)
            events = self.query_one("#events", Static)
            events.update(render_events(screen, max(1, events.size.height - 2)), layout=False)
        self.redraws += 1
        self.redraw_ns += time.perf_counter_ns() - start

    # ------------------------------------------------------------------ keys
    def action_quit_monitor(self) -> None:
        self.exit(0, return_code=0)

    def action_interrupt(self) -> None:
        self.exit(EXIT_INTERRUPTED, return_code=EXIT_INTERRUPTED)

    def action_freeze(self) -> None:
        self.frozen = not self.frozen
        self.redraw()

    def action_clear(self) -> None:
        self.state.clear_counters()
        self.redraw()

    def action_filter(self) -> None:
        box = self.query_one("#filter", Input)
        box.add_class("shown")
        box.value = self.needle
        box.focus()

    def on_input_changed(self, event: Input.Changed) -> None:
        self.needle = event.value.strip()
        self.redraw()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self._close_filter()

    def key_escape(self) -> None:
        box = self.query_one("#filter", Input)
        if box.has_class("shown"):
            self.needle = ""
            self._close_filter()

    def _close_filter(self) -> None:
        box = self.query_one("#filter", Input)
        box.remove_class("shown")
        self.set_focus(None)
        self.redraw()
