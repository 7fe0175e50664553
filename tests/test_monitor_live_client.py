"""rig.monitor.live_client against a Foxglove SDK server the test starts itself: subprotocol, advertise /
subscribe, messageData decoding, fetchAsset (rig://run, rig://dbc/...), a late advertise, a bad DBC,
garbage on the channels, the server going away; ``rig monitor --live`` by exit code and output."""

from __future__ import annotations

import base64
import json
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import foxglove
import pytest
from monitor_screen import wait_screen

from rig.monitor.live_client import LiveSource
from rig.monitor.source import SourceError
from rig.monitor.state import Level, MonitorState, Screen

REPO = Path(__file__).resolve().parents[1]
EMFS_DBC = REPO / "dbc" / "agt1500_emfs.dbc"
T0 = 1_767_225_600_000_000_000
MS = 1_000_000

RUN_INFO = {"name": "emfs_fuel", "config": "configs/emfs_fuel.yaml", "clock": "virtual", "period_ns": 1_000_000,
            "roles": ["plant", "ecu"], "dbc": ["agt1500_emfs.dbc"],
            "models": {"fms": "emfs.fuel_metering"},
            "nodes": {"fms": {"flow_pph": {"direction": "output", "unit": "PPH", "signal": "EMFS_Fuel.FuelFlow"}}}}


@dataclass
class FakeRig:
    """A Foxglove SDK server with the channels of a rig run and its assets."""

    dbc: bytes = field(default_factory=EMFS_DBC.read_bytes)
    run_info: bytes = field(default_factory=lambda: json.dumps(RUN_INFO).encode())
    ctx: foxglove.Context = field(default_factory=foxglove.Context)
    server: foxglove.WebSocketServer | None = None
    channels: dict[str, foxglove.Channel] = field(default_factory=dict)
    asked: list[str] = field(default_factory=list)
    state: bytes | None = None  # rig://state, when served

    def assets(self, uri: str) -> bytes | None:
        self.asked.append(uri)
        if uri == "rig://run":
            return self.run_info
        if uri == "rig://state":
            return self.state
        if uri == "rig://dbc/agt1500_emfs.dbc":
            return self.dbc
        return None

    def start(self, topics: tuple[str, ...]) -> int:
        for topic in topics:
            self.channel(topic)
        self.server = foxglove.start_server(host="127.0.0.1", port=0, context=self.ctx, asset_handler=self.assets)
        return int(self.server.port)

    def channel(self, topic: str) -> foxglove.Channel:
        if topic not in self.channels:
            self.channels[topic] = foxglove.Channel(topic, schema={"type": "object"}, message_encoding="json",
                                                    context=self.ctx)
        return self.channels[topic]

    def log(self, topic: str, doc: object, t_ns: int) -> None:
        data = doc if isinstance(doc, bytes) else json.dumps(doc).encode()
        self.channel(topic).log(data, log_time=t_ns)

    def frame(self, message: str, frame_id: int, t_ns: int, topic: str = "/can/tx") -> None:
        self.log(topic, {"bus": "plant", "id": frame_id, "extended": False, "fd": False, "error": False,
                         "remote": False, "brs": False, "esi": False, "dlc": 8,
                         "data": base64.b64encode(bytes(8)).decode(), "message": message}, t_ns)

    def stop(self) -> None:
        if self.server is not None:
            self.server.stop()
            self.server = None


TOPICS = ("/can/tx", "/can/rx", "/signals/EMFS_Fuel", "/nodes/fms", "/rig/stats", "/rig/events")


@pytest.fixture
def fake() -> Iterator[FakeRig]:
    rig = FakeRig()
    try:
        yield rig
    finally:
        rig.stop()


def row(screen: Screen, name: str) -> object:
    return next((r for r in screen.messages if r.name == name), None)


def wait_subscribed(fake: FakeRig, source: LiveSource, n: int) -> None:
    deadline = time.monotonic() + 10
    while len(source._subscribed) < n:  # the thread subscribes after the advertise
        assert time.monotonic() < deadline, source._subscribed
        time.sleep(0.02)
    time.sleep(0.3)  # the server has taken the subscriptions


def test_stream_decoded_into_the_state(fake: FakeRig) -> None:
    port = fake.start(TOPICS)
    state = MonitorState("live")
    with LiveSource("127.0.0.1", port) as source:
        source.open()
        assert source.server_info["op"] == "serverInfo"
        source.start()
        wait_subscribed(fake, source, len(TOPICS))
        # 10 ms frames of EMFS_Fuel for 1 s (100 Hz on the DBC's 10 ms), values, a node, stats, events
        for k in range(101):
            fake.frame("EMFS_Fuel", 514, T0 + k * 10 * MS)
        fake.frame("", 0x7FF, T0 + 5 * MS, topic="/can/rx")
        fake.log("/signals/EMFS_Fuel", {"FuelFlow": 812.5, "FuelFlowVoltage": 4.06, "MeteringValvePosition": None},
                 T0 + MS * 1000)
        fake.log("/nodes/fms", {"flow_pph": 812.5, "valve_pct": 40.0}, T0 + MS * 1000)
        fake.log("/rig/stats", {"final": False, "cycles": 1000, "lateness_us": {"p50": 3.0, "p99": 41.5},
                                "overruns": 0, "frames_in": 300, "frames_out": 400, "timeouts": 1,
                                "e2e_errors": 2}, T0 + MS * 1000)
        fake.log("/rig/events", {"kind": "e2e_state", "text": 'ecu: message "EMFS_Fuel" E2E INIT -> VALID',
                                 "role": "ecu", "message": "EMFS_Fuel", "state": "VALID"}, T0 + MS * 30)
        fake.log("/rig/events", {"kind": "timeout", "text": 'ecu: message "EMFS_Fuel" not received for 30 ms',
                                 "role": "ecu", "message": "EMFS_Fuel"}, T0 + MS * 1000)
        screen = wait_screen(source, state, lambda s: bool(s.nodes) and s.stats is not None and any(
            r.name == "EMFS_Fuel" and r.count == 101 and r.values and r.timeout.level is Level.BAD
            and r.cycle_ms == 10 for r in s.messages))
    fuel = row(screen, "EMFS_Fuel")
    assert fuel is not None
    assert fuel.frame_id == 0x202 and fuel.cycle_ms == 10  # from the served DBC
    assert float(fuel.rate.text) == pytest.approx(100.0, rel=0.02)
    assert fuel.timeout.text == "TIMEOUT" and fuel.e2e.text == "VALID" and fuel.e2e.level is Level.OK
    values = {v.name: v.text for v in fuel.values}
    assert values == {"FuelFlow": "812.5 PPH", "FuelFlowVoltage": "4.06 V", "MeteringValvePosition": "-"}
    assert screen.nodes[0].node == "fms" and screen.nodes[0].values[0].text == "812.5 PPH"  # rig://run units
    assert screen.stats is not None and screen.stats.lateness_p99_us == 41.5 and screen.stats.e2e_errors == 2
    assert "run emfs_fuel (virtual clock, 1000 us" in screen.run
    assert "unknown ids 1" in screen.traffic
    assert [e.kind for e in screen.events][-2:] == ["e2e_state", "timeout"]
    assert fake.asked[:3] == ["rig://run", "rig://state", "rig://dbc/agt1500_emfs.dbc"]


def test_late_channel_final_stats_then_server_gone(fake: FakeRig) -> None:
    """A channel advertised after the connect is subscribed too; the final stats say 'run ended', the
    server going away afterwards keeps that text."""
    port = fake.start(("/can/tx",))
    state = MonitorState("live")
    with LiveSource("127.0.0.1", port) as source:
        source.open()
        source.start()
        wait_subscribed(fake, source, 1)
        fake.channel("/rig/stats")
        wait_subscribed(fake, source, 2)
        fake.log("/rig/stats", {"final": True, "cycles": 3000, "lateness_us": {"p99": 12.0}, "e2e_errors": {},
                                "stopped_by": "duration"}, T0)
        screen = wait_screen(source, state, lambda s: s.stats is not None and s.stats.final)
        assert screen.status.text == "run ended: duration"
        fake.stop()
        wait_screen(source, state, lambda s: not source.running)
    assert state.screen().status.text == "run ended: duration"


def test_server_gone_says_disconnected(fake: FakeRig) -> None:
    port = fake.start(("/can/tx",))
    state = MonitorState("live")
    with LiveSource("127.0.0.1", port) as source:
        source.open()
        source.start()
        wait_subscribed(fake, source, 1)
        fake.stop()
        screen = wait_screen(source, state, lambda s: s.status.text == "disconnected")
    assert screen.status.level is Level.BAD


def test_bad_dbc_and_garbage_are_survived(fake: FakeRig) -> None:
    """A DBC that does not load: one warning, the monitor goes on without units; malformed payloads
    are counted as bad, never fatal."""
    fake.dbc = b"VERSION \"\"\nBO_ 514 EMFS_Fuel: 8 EMFS\n SG_ X : 0|99@1+ (1,0) [0|1] \"\" Y\n"
    port = fake.start(TOPICS)
    state = MonitorState("live")
    with LiveSource("127.0.0.1", port) as source:
        source.open()
        source.start()
        wait_subscribed(fake, source, len(TOPICS))
        fake.log("/can/tx", b"\xff\xfe not json", T0)
        fake.log("/can/tx", b"[1, 2]", T0)
        fake.log("/signals/EMFS_Fuel", b"{\"FuelFlow\": [1, 2], \"Ok\": 1.5, \"Name\": \"\\u001b[31mred\"}", T0)
        fake.log("/rig/events", {"kind": 7, "text": None}, T0)
        fake.log("/rig/stats", {"cycles": "many", "lateness_us": [1]}, T0)
        fake.frame("EMFS_Fuel", 514, T0 + MS)
        screen = wait_screen(source, state, lambda s: any(r.name == "EMFS_Fuel" and r.count == 1 and r.values
                                                         for r in s.messages) and s.stats is not None
                            and any("agt1500_emfs.dbc" in e.text for e in s.events))
        assert source.running
    warning = next(e for e in screen.events if "agt1500_emfs.dbc" in e.text)
    assert warning.kind == "warning" and "without its units" in warning.text and "/tmp" not in warning.text
    fuel = row(screen, "EMFS_Fuel")
    assert fuel is not None and fuel.cycle_ms is None
    values = {v.name: v.text for v in fuel.values}
    assert values == {"Ok": "1.5", "Name": " [31mred"}  # the list left out, the escape character gone
    assert "bad frames 2" in screen.traffic
    assert screen.stats is not None and screen.stats.cycles == 0


def test_nothing_listening_is_one_line_error() -> None:
    with pytest.raises(SourceError, match=r"^cannot connect to ws://127.0.0.1:1: "):
        LiveSource("127.0.0.1", 1, connect_timeout_s=2).open()


def test_late_client_takes_the_statuses_from_rig_state(fake: FakeRig) -> None:
    """A monitor that connects after the E2E state became VALID and a timeout began (events it never
    saw) shows both, from rig://state."""
    fake.state = json.dumps({"events": [
        {"log_ns": T0, "kind": "e2e_state", "text": 'ecu: message "EMFS_Fuel" E2E INIT -> VALID', "role": "ecu",
         "message": "EMFS_Fuel", "state": "VALID"},
        {"log_ns": T0 + MS, "kind": "timeout", "text": 'ecu: message "EMFS_Supply" not received for 300 ms',
         "role": "ecu", "message": "EMFS_Supply"}]}).encode()
    port = fake.start(TOPICS)
    state = MonitorState("live")
    with LiveSource("127.0.0.1", port) as source:
        source.open()
        source.start()
        wait_subscribed(fake, source, len(TOPICS))
        for k in range(20):
            fake.frame("EMFS_Fuel", 514, T0 + k * 10 * MS)
        screen = wait_screen(source, state, lambda s: any(r.name == "EMFS_Fuel" and r.e2e.text == "VALID"
                                                         for r in s.messages))
        screen = wait_screen(source, state, lambda s: any(r.name == "EMFS_Supply" and r.timeout.text == "TIMEOUT"
                                                         for r in s.messages))
    assert "rig://state" in fake.asked
    assert [e.kind for e in screen.events][:2] == ["e2e_state", "timeout"]


def test_bad_address_exit_2() -> None:
    """A --live that is no [HOST:]PORT (or port 0): argparse's usage error, exit 2, no traceback."""
    for bad in ("host:", "99999", "1:2:3", "x", "127.0.0.1:0"):
        r = rig("monitor", "--live", bad)
        assert r.returncode == 2, (bad, r.stderr)
        assert "Traceback" not in r.stderr and "--live" in r.stderr


def rig(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rig", *args], capture_output=True, text=True, cwd=REPO,
                          timeout=timeout)


def test_cli_nothing_listening_exits_1() -> None:
    done = rig("monitor", "--live", "127.0.0.1:1", "--once", "1")
    assert done.returncode == 1
    assert done.stderr.startswith("rig monitor: cannot connect to ws://127.0.0.1:1: ")
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr


def test_cli_once_prints_a_snapshot(fake: FakeRig) -> None:
    """``--once``: the values a server sends appear in the text snapshot; exit 0."""
    port = fake.start(TOPICS)
    proc = subprocess.Popen([sys.executable, "-m", "rig", "monitor", "--live", str(port), "--once", "4"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    try:
        deadline = time.monotonic() + 3.0
        k = 0
        while time.monotonic() < deadline:  # the client subscribes when it is up: send for a while
            fake.frame("EMFS_Fuel", 514, T0 + k * 10 * MS)
            fake.log("/signals/EMFS_Fuel", {"FuelFlow": 777.5}, T0 + k * 10 * MS)
            k += 1
            time.sleep(0.01)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "EMFS_Fuel" in out and "FuelFlow=777.5 PPH" in out and "0x202" in out
    assert "Traceback" not in err
