"""rig.monitor.bus_source on an in-process ``local:`` bus (values, rate, E2E, timeouts, unknown ids,
bad frames, a flood), and the Textual app through its pilot: keys, filter, freeze, clear, quit; the
CLI's one-line errors for a bad bus spec and a bad DBC."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import time
import uuid
from pathlib import Path

import can
import pytest
from monitor_screen import wait_screen
from rich.console import Console

from rig.bus import RigBus, open_bus
from rig.codec.database import compile_database
from rig.dbc import load_dbc
from rig.e2e import E2ETransmitter, e2e_spec
from rig.monitor.app import REFRESH_S, MonitorApp
from rig.monitor.bus_source import BusSource
from rig.monitor.source import EventUpdate, FramesSeen, SignalsUpdate, Source, Tick, Update
from rig.monitor.state import Level, MessageRow, MonitorState, Screen

REPO = Path(__file__).resolve().parents[1]
EMFS_DBC = REPO / "dbc" / "agt1500_emfs.dbc"
DB = compile_database(load_dbc(EMFS_DBC))
FUEL = DB.get_message_by_name("EMFS_Fuel")


def channel() -> str:
    return f"local:mon-{uuid.uuid4().hex[:8]}"


def fuel_frames(n: int) -> list[bytes]:
    spec = e2e_spec(FUEL)
    assert spec is not None
    tx = E2ETransmitter(FUEL, spec)
    return [tx.encode({"FuelFlow": 800.0 + k, "FuelFlowVoltage": 4.0, "MeteringValvePosition": 40.0})
            for k in range(n)]


def send(bus: RigBus, frame_id: int, data: bytes, **kw: object) -> None:
    bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False, **kw))  # type: ignore[arg-type]


def row(screen: Screen, name: str) -> MessageRow | None:
    return next((r for r in screen.messages if r.name == name), None)


def test_bus_values_rate_e2e_timeout_unknown_bad() -> None:
    spec = channel()
    state = MonitorState("bus")
    with BusSource(spec, [str(EMFS_DBC)], flush_ns=20_000_000) as source, open_bus(spec) as sender:
        source.open()
        source.start()
        frames = fuel_frames(60)
        for data in frames[:50]:  # 10 ms apart, as its DBC cycle
            send(sender, 0x202, data)
            time.sleep(0.01)
        send(sender, 0x7AB, b"\x01\x02")  # no DBC has it
        send(sender, 0x202, b"\x00\x01")  # too short for EMFS_Fuel
        screen = wait_screen(source, state, lambda s: (r := row(s, "EMFS_Fuel")) is not None and r.count == 51
                      and r.e2e.text == "VALID" and "unknown ids 1 (0x7AB)" in s.traffic)
        fuel = row(screen, "EMFS_Fuel")
        assert fuel is not None and fuel.bad == 1 and fuel.cycle_ms == 10
        assert {v.name: v.text for v in fuel.values}["FuelFlow"] == "849 PPH"  # the last good frame
        assert 50.0 < float(fuel.rate.text) < 110.0  # sleep(0.01) on a loaded machine: about 100 Hz
        assert "bad frames 1" in screen.traffic and fuel.timeout.text == "ok"
        # silent: after 3 cycle times a TIMEOUT, in red; a garbage CRC makes E2E degrade
        screen = wait_screen(source, state, lambda s: (r := row(s, "EMFS_Fuel")) is not None and r.timeout.text == "TIMEOUT")
        assert any(e.kind == "timeout" and "EMFS_Fuel" in e.text for e in screen.events)
        bad_crc = bytes([frames[50][0] ^ 0xFF]) + frames[50][1:]
        for data in (bad_crc, bad_crc, bad_crc, bad_crc):
            send(sender, 0x202, data)
        screen = wait_screen(source, state, lambda s: (r := row(s, "EMFS_Fuel")) is not None and r.count == 55
                      and r.e2e.level is Level.BAD)
        assert any(e.kind == "timeout_end" for e in screen.events)  # a bad frame is a reception too
        fuel = row(screen, "EMFS_Fuel")
        assert fuel is not None and fuel.e2e.text == "INVALID"
        assert {v.name: v.text for v in fuel.values}["FuelFlow"] == "849 PPH"  # bad-CRC values not shown
    assert not source.running


def test_flood_is_bounded_and_garbage_never_fatal() -> None:
    spec = channel()
    state = MonitorState("bus")
    with BusSource(spec, [str(EMFS_DBC)], flush_ns=50_000_000) as source, open_bus(spec) as sender:
        source.open()
        source.start()
        for k in range(20_000):  # as fast as the sender goes, random ids and lengths
            send(sender, (k * 7919) % 0x800, bytes((k + j) & 0xFF for j in range(k % 9)))
        send(sender, 0x1FFFFFFF & 0x7FF, b"")
        screen = wait_screen(source, state, lambda s: s.traffic.startswith("frames 20001 "), timeout=30)
        assert source.running and source.updates.dropped == 0
        assert len(screen.messages) <= 7  # the DBC's messages only; unknown ids counted
        assert "unknown ids" in screen.traffic


def test_cli_bad_bus_and_bad_dbc_are_one_line(tmp_path: Path) -> None:
    def monitor(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "rig", "monitor", *args], capture_output=True, text=True,
                              cwd=REPO, timeout=60)

    done = monitor("--bus", "nosuchbus:0", "--dbc", str(EMFS_DBC), "--once", "1")
    assert done.returncode == 1 and done.stderr.startswith('rig monitor: Unknown CAN interface "nosuchbus"')
    assert done.stderr.count("\n") == 1
    bad = tmp_path / "bad.dbc"
    bad.write_text('VERSION ""\nBO_ 1 M: 8 N\n SG_ S : 0|99@1+ (1,0) [0|1] "" N\n')
    done = monitor("--bus", "local:x", "--dbc", str(bad), "--once", "1")
    assert done.returncode == 1 and done.stderr.startswith(f"rig monitor: {bad}") and done.stderr.count("\n") == 1
    done = monitor("--bus", "local:x", "--once", "1")
    assert done.returncode == 2 and "--bus needs at least one --dbc" in done.stderr
    done = monitor("--bus", "local:x", "--dbc", str(EMFS_DBC))  # no terminal here, no --once
    assert done.returncode == 2 and "needs a terminal" in done.stderr
    for out in (done,):
        assert "Traceback" not in out.stderr


def test_cli_once_on_a_bus_in_process_is_a_snapshot() -> None:
    """``--once`` on a bus no one sends on: an empty but complete snapshot, exit 0."""
    done = subprocess.run([sys.executable, "-m", "rig", "monitor", "--bus", "local:quiet", "--dbc", str(EMFS_DBC),
                           "--once", "0.5"], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "rig monitor  bus local:quiet" in done.stdout and "frames 0  unknown ids 0" in done.stdout


# ---------------------------------------------------------------------- the app through its pilot


class ScriptedSource(Source):
    """A source whose updates the test pushes itself (no thread, no socket)."""

    description = "test source"

    def _open(self) -> None:
        pass

    def _run(self) -> None:
        pass

    def _close(self) -> None:
        pass

    def feed(self, updates: list[Update]) -> None:
        self._push(updates)


def shown(app: MonitorApp, widget: str) -> str:
    from textual.widgets import Static

    console = Console(width=160, record=True, file=open("/dev/null", "w"))  # noqa: SIM115
    console.print(app.query_one(f"#{widget}", Static).content)
    text = console.export_text()
    console.file.close()
    return text


MS = 1_000_000


def frames(message: str, start_ms: int, n: int, values: dict[str, float]) -> list[Update]:
    return [FramesSeen(message, n, tuple((start_ms + 10 * k) * MS for k in range(n))),
            SignalsUpdate(message, values), Tick((start_ms + 10 * n) * MS)]


def test_app_keys_filter_freeze_clear_quit() -> None:
    async def scenario() -> tuple[int | None, list[str]]:
        source = ScriptedSource()
        source.open()
        app = MonitorApp(source)
        seen: list[str] = []
        async with app.run_test(size=(160, 48)) as pilot:
            source.feed(frames("EMFS_Fuel", 0, 100, {"FuelFlow": 801.0}) +
                        frames("EMFS_Supply", 0, 10, {"SupplyPressure": 9.0}))
            await pilot.pause(0.3)
            table = shown(app, "table")
            assert "EMFS_Fuel" in table and "FuelFlow=801" in table and "EMFS_Supply" in table
            assert "Freeze" in shown_footer(app)
            # filter: '/' then text: only the matching message stays
            await pilot.press("slash", *"supply")
            await pilot.pause(0.2)
            table = shown(app, "table")
            assert "EMFS_Supply" in table and "EMFS_Fuel" not in table
            assert "filter: supply" in shown(app, "header")
            await pilot.press("enter")  # keeps the filter, the keys are the app's again
            await pilot.press("escape")
            assert app.needle == "supply"
            await pilot.press("f", "escape")  # f opens it too; Escape clears it
            await pilot.pause(0.2)
            assert app.needle == "" and "EMFS_Fuel" in shown(app, "table")
            # freeze: new data are consumed, not shown; the header says FROZEN
            await pilot.press("space")
            source.feed(frames("EMFS_Fuel", 1000, 10, {"FuelFlow": 955.5}))
            await pilot.pause(0.3)
            assert "FROZEN" in shown(app, "header") and "FuelFlow=801" in shown(app, "table")
            assert len(source.updates) == 0  # drained while frozen
            await pilot.press("space")
            await pilot.pause(0.2)
            assert "FROZEN" not in shown(app, "header") and "FuelFlow=955.5" in shown(app, "table")
            # an event in red, then c clears the counts
            source.feed([EventUpdate(0, "timeout", 'ecu: message "EMFS_Fuel" not received for 30 ms',
                                     "EMFS_Fuel", "ecu")])
            await pilot.pause(0.3)
            assert "TIMEOUT" in shown(app, "table") and "not received for 30 ms" in shown(app, "events")
            assert " 110 " in shown(app, "table")
            await pilot.press("c")
            await pilot.pause(0.2)
            assert " 110 " not in shown(app, "table") and "FuelFlow=955.5" in shown(app, "table")
            seen.append(shown(app, "table"))
            await pilot.press("q")
            await pilot.pause(0.1)
        return app.return_code, seen

    code, _ = asyncio.run(scenario())
    assert code == 0


def shown_footer(app: MonitorApp) -> str:
    """The descriptions of the keys the footer shows."""
    return " ".join(b.binding.description for b in app.active_bindings.values() if b.binding.show)


def test_app_ctrl_c_is_130() -> None:
    async def scenario() -> int | None:
        source = ScriptedSource()
        source.open()
        app = MonitorApp(source)
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.press("ctrl+c")
            await pilot.pause(0.1)
        return app.return_code

    assert asyncio.run(scenario()) == 130


@pytest.mark.parametrize("n_messages", [30])
def test_app_draws_at_most_ten_times_a_second_under_load(n_messages: int) -> None:
    """Updates of 30 messages at 1 kHz each for 1.5 s: the timer redraws ~10 times a second, the queue
    never backs up (each tick drains everything pushed since)."""
    async def scenario() -> tuple[int, int, float]:
        source = ScriptedSource()
        source.open()
        app = MonitorApp(source)
        opened = time.monotonic()
        async with app.run_test(size=(160, 48)) as pilot:
            start = time.monotonic()
            t_ms = 0
            while time.monotonic() - start < 1.5:
                batch: list[Update] = []
                for m in range(n_messages):
                    batch.append(FramesSeen(f"Msg{m:02d}", 50, tuple((t_ms + k) * MS for k in range(50))))
                    batch.append(SignalsUpdate(f"Msg{m:02d}", {f"S{i}": float(t_ms + i) for i in range(8)}))
                batch.append(Tick((t_ms + 50) * MS))
                source.feed(batch)
                t_ms += 50
                await pilot.pause(0.05)
            await pilot.pause(0.2)
            backlog = len(source.updates)
            redraws = app.redraws
        return redraws, backlog, time.monotonic() - opened

    redraws, backlog, elapsed_s = asyncio.run(scenario())
    assert backlog == 0
    # the timer's ticks (REFRESH_S) over the app's whole life, measured (a loaded machine stretches
    # it), plus the first draw
    assert 0 < redraws <= elapsed_s / REFRESH_S + 1, (redraws, elapsed_s)
