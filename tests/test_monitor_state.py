"""rig.monitor.state: rates over the sliding window, statuses from events, filter, clear, bounds, the
end of a stream, untrusted texts."""

from __future__ import annotations

import pytest

from rig.monitor.source import (
    BusCounters,
    CatalogUpdate,
    EndUpdate,
    EventUpdate,
    FramesSeen,
    MessageInfo,
    NodeInfo,
    NodeUpdate,
    SignalInfo,
    SignalsUpdate,
    StatsUpdate,
    Tick,
    UpdateQueue,
)
from rig.monitor.state import (
    EVENTS_MAX,
    MESSAGES_MAX,
    RATE_TIMES_MAX,
    Level,
    MessageRow,
    MonitorState,
    clean_text,
)

MS = 1_000_000
S = 1_000_000_000
FUEL = MessageInfo("EMFS_Fuel", 0x202, False, 10, (SignalInfo("FuelFlow", "PPH"), SignalInfo("Mode", "")), True)
SUPPLY = MessageInfo("EMFS_Supply", 0x203, False, 100, (SignalInfo("SupplyPressure", "bar"),), False)


def periodic(message: str, period_ns: int, start_ns: int, n: int) -> FramesSeen:
    return FramesSeen(message, n, tuple(start_ns + k * period_ns for k in range(n)))


def row(state: MonitorState, name: str, needle: str = "") -> MessageRow:
    return next(r for r in state.screen(needle).messages if r.name == name)


def fed() -> MonitorState:
    state = MonitorState("test")
    state.apply(CatalogUpdate((FUEL, SUPPLY), (NodeInfo("fms", {"flow_pph": "PPH"}),)))
    state.apply(periodic("EMFS_Fuel", 10 * MS, 0, 300))  # 3 s at 100 Hz
    state.apply(periodic("EMFS_Supply", 100 * MS, 0, 30))
    state.apply(SignalsUpdate("EMFS_Fuel", {"FuelFlow": 812.25, "Mode": "RUN"}))
    state.apply(SignalsUpdate("EMFS_Supply", {"SupplyPressure": 9.0}))
    state.apply(Tick(2995 * MS))
    return state


def test_rate_against_the_dbc_cycle() -> None:
    state = fed()
    fuel, supply = row(state, "EMFS_Fuel"), row(state, "EMFS_Supply")
    assert float(fuel.rate.text) == pytest.approx(100.0) and fuel.rate.level is Level.OK
    assert float(supply.rate.text) == pytest.approx(10.0) and supply.rate.level is Level.OK
    assert fuel.cycle_ms == 10 and fuel.count == 300 and fuel.frame_id == 0x202
    assert {v.name: v.text for v in fuel.values} == {"FuelFlow": "812.25 PPH", "Mode": "RUN"}
    assert fuel.timeout.text == "ok" and fuel.timeout.level is Level.OK


def test_rate_off_the_dbc_is_yellow_and_silence_decays_to_zero() -> None:
    state = MonitorState()
    state.apply(CatalogUpdate((FUEL,)))
    state.apply(periodic("EMFS_Fuel", 20 * MS, 0, 100))  # 50 Hz on a 10 ms message
    state.apply(Tick(1990 * MS))
    fuel = row(state, "EMFS_Fuel")
    assert float(fuel.rate.text) == pytest.approx(50.0) and fuel.rate.level is Level.DEGRADED
    state.apply(Tick(2980 * MS))  # silent for 1 s: the rate falls, not held
    assert float(row(state, "EMFS_Fuel").rate.text) < 30.0
    state.apply(Tick(5 * S))
    assert row(state, "EMFS_Fuel").rate.text == "0.0"


def test_timeout_and_e2e_from_events() -> None:
    state = fed()
    state.apply(EventUpdate(3 * S, "e2e_state", "E2E INIT -> VALID", "EMFS_Fuel", "ecu", "VALID"))
    assert row(state, "EMFS_Fuel").e2e.level is Level.OK
    state.apply(EventUpdate(3 * S, "timeout", "not received", "EMFS_Fuel", "ecu"))
    state.apply(EventUpdate(3 * S, "e2e_state", "VALID -> INVALID", "EMFS_Fuel", "ecu", "INVALID"))
    fuel = row(state, "EMFS_Fuel")
    assert fuel.timeout.text == "TIMEOUT" and fuel.timeout.level is Level.BAD and fuel.rate.level is Level.BAD
    assert fuel.e2e.text == "INVALID" and fuel.e2e.level is Level.BAD
    # a second role still times out after the first one's timeout_end
    state.apply(EventUpdate(3 * S, "timeout", "", "EMFS_Fuel", "plant"))
    state.apply(EventUpdate(4 * S, "timeout_end", "received again", "EMFS_Fuel", "ecu"))
    assert row(state, "EMFS_Fuel").timeout.level is Level.BAD
    state.apply(EventUpdate(4 * S, "timeout_end", "received again", "EMFS_Fuel", "plant"))
    state.apply(EventUpdate(4 * S, "e2e_state", "INVALID -> INIT", "EMFS_Fuel", "ecu", "INIT"))
    fuel = row(state, "EMFS_Fuel")
    assert fuel.timeout.level is Level.OK and fuel.e2e.level is Level.DEGRADED
    assert row(state, "EMFS_Supply").e2e.text == "none"  # no E2E layout in its DBC
    kinds = [(e.kind, e.level) for e in state.screen().events]
    assert ("timeout", Level.BAD) in kinds and ("timeout_end", Level.OK) in kinds
    assert len(kinds) == 6  # an event without text (a rate-limited state) has no line


def test_filter_by_message_signal_and_node() -> None:
    state = fed()
    state.apply(NodeUpdate("fms", {"flow_pph": 812.0, "valve_pct": 41.0}))
    screen = state.screen("supply")
    assert [r.name for r in screen.messages] == ["EMFS_Supply"] and not screen.nodes
    screen = state.screen("FUELFLOW")  # a signal: its message with that signal only
    assert [r.name for r in screen.messages] == ["EMFS_Fuel"]
    assert [v.name for v in screen.messages[0].values] == ["FuelFlow"]
    screen = state.screen("valve")
    assert not screen.messages and screen.nodes[0].node == "fms"
    assert [v.text for v in screen.nodes[0].values] == ["41"]
    assert state.screen("fms").nodes[0].values[0].text == "812 PPH"  # the node's unit from rig://run
    assert len(state.screen().messages) == 2


def test_clear_counters_keeps_values() -> None:
    state = fed()
    state.apply(BusCounters(330, 4, (0x7FF,), 2, 1, 0))
    state.clear_counters()
    fuel = row(state, "EMFS_Fuel")
    assert fuel.count == 0 and fuel.rate.text == "0.0" and fuel.values
    assert "unknown ids 0" in state.screen().traffic and "bad frames 0" in state.screen().traffic
    state.apply(FramesSeen("EMFS_Fuel", 3, (3 * S, 3 * S + 10 * MS, 3 * S + 20 * MS)))
    state.apply(BusCounters(340, 5, (0x7FF,), 2, 1, 0))
    assert row(state, "EMFS_Fuel").count == 3
    assert "frames 10  unknown ids 1 (0x7FF)" in state.screen().traffic


def test_stats_final_and_end() -> None:
    state = MonitorState("live ws://x")
    state.apply(StatsUpdate(1000, 40.0, 0, 0, 0, 10, 10))
    state.apply(StatsUpdate(2000, 25.0, 1, 2, 3, 20, 20))
    s = state.screen().stats
    assert s is not None and s.lateness_p99_us == 25.0 and s.worst_p99_us == 40.0 and s.overruns == 1
    assert state.screen().status.text == "receiving"
    state.apply(StatsUpdate(3000, 30.0, 1, 2, 3, 30, 30, final=True, stopped_by="duration"))
    state.apply(EndUpdate("disconnected"))
    assert state.screen().status.text == "run ended: duration"  # the first reason stays
    other = MonitorState()
    other.apply(EndUpdate("disconnected"))
    assert other.screen().status.text == "disconnected" and other.screen().status.level is Level.BAD


def test_bounds_and_untrusted_text() -> None:
    state = MonitorState()
    for k in range(MESSAGES_MAX + 10):
        state.apply(FramesSeen(f"M{k}", 1, (k,)))
    assert len(state.screen().messages) == MESSAGES_MAX and state.names_dropped == 10
    for k in range(EVENTS_MAX + 50):
        state.apply(EventUpdate(k, "info", f"event {k}"))
    events = state.screen().events
    assert len(events) == EVENTS_MAX and events[-1].text == f"event {EVENTS_MAX + 49}"
    flood = MonitorState()
    flood.apply(FramesSeen("X", 100_000, tuple(range(0, 100_000 * 10_000, 10_000))))  # 100 kHz for 1 s
    flood.apply(Tick(100_000 * 10_000))
    assert float(row(flood, "X").rate.text) == pytest.approx(100_000, rel=0.01)
    assert len(flood._messages["X"].times) == RATE_TIMES_MAX
    assert clean_text("a\x1b[2Jb\nc") == "a [2Jb c"
    assert len(clean_text("x" * 10_000)) == 240
    state.apply(EventUpdate(0, "timeout\x07", "\x1b]0;title\x07", "M1", "r"))
    assert state.screen().events[-1].text == " ]0;title "


def test_queue_drains_in_order_and_drops_the_oldest_when_full() -> None:
    q = UpdateQueue(maxlen=5)
    q.put_many(Tick(k) for k in range(8))
    assert q.dropped == 3 and len(q) == 5
    assert q.drain(2) == [Tick(3), Tick(4)]
    assert q.drain(100) == [Tick(5), Tick(6), Tick(7)] and q.drain(1) == []
