"""``rig run CONFIG --live``: the Foxglove live stream, as a client of the published protocol sees it.

The client (tests/foxglove_client.py) is written against the Foxglove WebSocket spec, not the rig's
code. What it receives is checked against the MCAP log of the same run: the same channels with the
same schemas, advertised before the first message, and every message it got is one the log holds
(topic, log time and JSON bytes).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

sys.path.insert(0, str(Path(__file__).parent))
from foxglove_client import Client

from rig.errors import ConfigError
from rig.live import LiveAddress, parse_address

ROOT = Path(__file__).resolve().parents[1]
RIG = [sys.executable, "-m", "rig"]


class RunningRig:
    """``rig run ... --live 127.0.0.1:0`` (or another ``rig`` command) as a process; its URL from its
    output. Its output is read by threads from the start to the end: ``communicate`` after a partial
    read would lose the lines the text wrapper had already buffered."""

    def __init__(self, *args: str, command: str = "run") -> None:
        self.proc = subprocess.Popen([*RIG, command, *args], cwd=ROOT, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.out: list[str] = []
        self.err: list[str] = []
        self._has_url = threading.Event()
        self.url = ""
        self._readers = [threading.Thread(target=self._read_out, daemon=True),
                         threading.Thread(target=self._read_err, daemon=True)]
        for t in self._readers:
            t.start()
        self._has_url.wait(120)
        if not self.url:
            self.proc.wait(30)
            for t in self._readers:
                t.join(10)
            pytest.fail(f"no live line: {''.join(self.out)} {''.join(self.err)}")

    def _read_out(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.out.append(line)
            m = re.search(r"live: (ws://\S+)", line)
            if m and not self.url:
                self.url = m.group(1)
                self._has_url.set()
        self._has_url.set()  # the process ended without one

    def _read_err(self) -> None:
        assert self.proc.stderr is not None
        self.err.extend(self.proc.stderr)

    def finish(self, timeout: float = 120) -> tuple[int, str, str]:
        code = self.proc.wait(timeout)
        for t in self._readers:
            t.join(timeout)
        return code, "".join(self.out), "".join(self.err)


def mcap_messages(path: Path) -> tuple[dict[str, tuple[str, str]], set[tuple[str, int, bytes]]]:
    """The log's channels (topic -> schema name, schema text) and its messages, read with the mcap package."""
    channels: dict[str, tuple[str, str]] = {}
    messages: set[tuple[str, int, bytes]] = set()
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema is not None
            channels[channel.topic] = (schema.name, schema.data.decode())
            messages.add((channel.topic, message.log_time, message.data))
    return channels, messages


def test_live_stream_matches_the_log(tmp_path: Path) -> None:
    """A client subscribes every channel, fetches the run's assets, and receives the run: the
    channels of the log were all advertised in the first advertise, with the log's schemas, and
    every message received is the log's (same topic, log time and bytes)."""
    log = tmp_path / "run.mcap"
    rig = RunningRig("configs/emfs_full.yaml", "--clock", "wall", "--duration", "4", "--log", str(log),
                     "--live", "127.0.0.1:0")
    client = Client.connect(rig.url)
    client.subscribe_all()
    client.fetch_asset("rig://run", 1)
    client.fetch_asset("rig://dbc/agt1500_emfs.dbc", 2)
    client.fetch_asset("rig://nothing", 3)
    client.read_for(1.5)  # the E2E states have become VALID by then
    client.fetch_asset("rig://state", 4)
    client.read_until_closed()
    code, out, err = rig.finish()
    assert code == 0, out + err
    assert client.server_info["name"] == "rig emfs_full"

    channels, logged = mcap_messages(log)
    # every channel of the log was in the first advertise, with the log's schema
    assert set(channels) <= set(client.first_advertise), set(channels) - set(client.first_advertise)
    advertised = {c.topic: c for c in client.channels.values()}
    for topic, (name, schema) in channels.items():
        a = advertised[topic]
        assert (a.schema_name, a.encoding, a.schema_encoding) == (name, "json", "jsonschema"), topic
        assert json.loads(a.schema) == json.loads(schema), topic

    # what came is the log's, byte for byte; and a good part of the run came
    got = {(r.topic, r.log_time_ns, r.payload) for r in client.received}
    assert len(got) == len(client.received)
    assert got <= logged, sorted(got - logged)[:3]
    topics = {r.topic for r in client.received}
    for topic in ("/can/tx", "/signals/EMFS_Fuel", "/signals/DECU_FuelCmd", "/nodes/decu", "/rig/stats"):
        assert topic in topics, topic
    fuel = [json.loads(r.payload) for r in client.received if r.topic == "/signals/EMFS_Fuel"]
    assert len(fuel) > 200, len(fuel)  # 100 Hz for 4 s, minus the time to connect
    assert all(f["FuelFlow"] >= 0 for f in fuel)
    stats = [json.loads(r.payload) for r in client.received if r.topic == "/rig/stats"]
    assert stats[-1]["final"] is True and stats[-1]["stopped_by"] == "duration"

    # the assets: what a recorded log holds as attachments
    status, error, data = client.assets[1]
    assert error == ""
    run = json.loads(data)
    assert status == 0 and run["name"] == "emfs_full" and run["clock"] == "wall" and run["dbc"] == ["agt1500_emfs.dbc"]
    assert run["signals"]["EMFS_Fuel"][2:] == ["FuelFlow", "FuelFlowVoltage", "MeteringValvePosition"]
    assert run["nodes"]["decu"]["demand_pph"]["unit"] == "PPH"
    assert client.assets[2][0] == 0 and client.assets[2][2] == (ROOT / "dbc/agt1500_emfs.dbc").read_bytes()
    assert client.assets[3][0] != 0
    # rig://state: the latest E2E state per received message, as its events said (before this client came)
    status, error, data = client.assets[4]
    state = {(e["role"], e["message"]): e for e in json.loads(data)["events"] if e["kind"] == "e2e_state"}
    assert status == 0 and state[("ecu", "EMFS_Fuel")]["state"] == "VALID"
    assert state[("plant", "DECU_FuelCmd")]["state"] == "VALID"

    assert "no authentication" in out
    m = re.search(r"live stream ws://\S+: 1 client\(s\), (\d+) messages sent, (\d+) offered", out)
    assert m, out
    assert int(m.group(2)) >= len(client.received)


def test_a_hostile_client_does_not_disturb_the_run(tmp_path: Path) -> None:
    """A client's messages are input from outside: garbage text and binary frames, unknown ops,
    subscriptions of channels that do not exist or with ids of the wrong type, a path outside the
    assets, an asset name of a megabyte. The run ends as it would, nothing leaks from the file
    system, and another client's stream is the log's."""
    log = tmp_path / "run.mcap"
    rig = RunningRig("configs/emfs_fuel.yaml", "--clock", "wall", "--duration", "3", "--log", str(log),
                     "--live", "127.0.0.1:0")
    good = Client.connect(rig.url)
    good.subscribe_all()
    bad = Client.connect(rig.url)
    ws = bad.ws
    hostile: list[str | bytes] = [
        "{{{ not json", "[]", "null", json.dumps({"op": "takeOver"}), json.dumps({"nothing": 1}),
        json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 999_999}]}),
        json.dumps({"op": "subscribe", "subscriptions": [{"id": "x", "channelId": -1}, {"id": 2 ** 40}]}),
        json.dumps({"op": "subscribe", "subscriptions": "all"}),
        json.dumps({"op": "unsubscribe", "subscriptionIds": [12345, "y"]}),
        json.dumps({"op": "fetchAsset", "uri": "rig://dbc/../../../../etc/passwd", "requestId": 7}),
        json.dumps({"op": "fetchAsset", "uri": "file:///etc/passwd", "requestId": 8}),
        json.dumps({"op": "fetchAsset", "uri": "rig://" + "a" * 1_000_000, "requestId": 9}),
        json.dumps({"op": "fetchAsset", "uri": 42, "requestId": "z"}),
        b"\xff" * 64, b"\x01", b"",
    ]
    for frame in hostile:
        try:
            ws.send(frame)
        except Exception:  # the server may close a connection it cannot take: what it does with it is its own
            break
    deadline = time.monotonic() + 20
    while len(bad.assets) < 3 and time.monotonic() < deadline:  # the three answers, however loaded the machine
        bad.read_for(0.2)
    good.read_until_closed()
    code, out, err = rig.finish()
    assert code == 0, out + err
    assert "Traceback" not in err
    passwd = Path("/etc/passwd").read_bytes()
    assert sorted(bad.assets) == [7, 8, 9]  # the connection stayed: each asking answered, as an error
    for status, error, data in bad.assets.values():
        assert status != 0 and "not found" in error and passwd[:32] not in data
    _, logged = mcap_messages(log)
    got = {(r.topic, r.log_time_ns, r.payload) for r in good.received}
    assert got <= logged
    stats = [json.loads(r.payload) for r in good.received if r.topic == "/rig/stats"]
    assert stats[-1]["final"] is True and stats[-1]["stopped_by"] == "duration"


def test_a_stalled_client_does_not_hold_the_run(tmp_path: Path) -> None:
    """One client subscribes and never reads (a small socket buffer, a small backlog); another reads.
    The run ends at its duration, exit 0; the reader gets the log's messages; the stalled client's
    full outbox is reported."""
    log = tmp_path / "run.mcap"
    rig = RunningRig("configs/emfs_full.yaml", "--clock", "virtual", "--duration", "30", "--log", str(log),
                     "--live", "127.0.0.1:0", "--live-backlog", "16")
    stalled = Client.connect(rig.url, rcvbuf=4096)
    stalled.subscribe_all()
    reader = Client.connect(rig.url)
    reader.subscribe_all()
    thread = threading.Thread(target=reader.read_until_closed, daemon=True)
    thread.start()
    code, out, err = rig.finish(timeout=300)
    thread.join(60)
    assert code == 0, out + err
    assert "stopped by duration" in out
    _, logged = mcap_messages(log)
    got = {(r.topic, r.log_time_ns, r.payload) for r in reader.received}
    assert got and got <= logged
    assert "a client fell behind" in out, out
    stalled.read_until_closed(timeout_s=10)
    m = re.search(r"(\d+) offered to clients", out)
    print(f"stalled client: {len(stalled.received)} received, reader {len(reader.received)}; {out[-300:]}")
    assert m and len(stalled.received) < int(m.group(1)) / 2  # it lost most of what it was offered


def test_address_taken_is_one_line(tmp_path: Path) -> None:
    """A second run on the same port: exit 2, one line naming the address, no traceback."""
    first = RunningRig("configs/emfs_full.yaml", "--clock", "wall", "--duration", "30", "--no-log",
                       "--live", "127.0.0.1:0", "-q")
    try:
        port = first.url.rsplit(":", 1)[1]
        r = subprocess.run([*RIG, "run", "configs/emfs_full.yaml", "--no-log", "--live", f"127.0.0.1:{port}"],
                           cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert r.returncode == 2  # the rig's exit code for a setup it refuses
        assert "Traceback" not in r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and f"--live 127.0.0.1:{port}: cannot listen" in lines[0], r.stderr
    finally:
        first.proc.terminate()
        first.finish()


@pytest.mark.parametrize(("text", "host", "port", "loopback"), [
    ("", "127.0.0.1", 8765, True),
    ("9000", "127.0.0.1", 9000, True),
    ("localhost:0", "localhost", 0, True),
    ("0.0.0.0:8765", "0.0.0.0", 8765, False),
    ("[::1]:8765", "::1", 8765, True),
    ("192.168.1.10:8765", "192.168.1.10", 8765, False),
])
def test_parse_address(text: str, host: str, port: int, loopback: bool) -> None:
    a = parse_address(text)
    assert a == LiveAddress(host, port) and a.loopback is loopback


@pytest.mark.parametrize(("text", "says"), [
    ("x", "expected a port number"), ("127.0.0.1:70000", "0..65535"), (":8765", "[HOST:]PORT"),
    ("::1:8765", "in brackets"), ("[::1:8765", "[HOST:]PORT"),
])
def test_bad_address_is_one_line(text: str, says: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(says)):
        parse_address(text)


@pytest.mark.parametrize(("command", "target"), [("run", "configs/emfs_full.yaml"),
                                                 ("test", "sequences/emfs_fuel/pla_steps.seq.yaml")])
def test_bad_live_options_exit_2(command: str, target: str) -> None:
    """A bad address, backlog or wait, or a wait without a stream: exit 2 and one line naming the
    option, before anything runs."""
    for extra, option in ((["--live", "nope"], "--live"), (["--live", "8765", "--live-backlog", "0"], "--live-backlog"),
                          (["--live", "8765", "--live-wait", "-1"], "--live-wait"), (["--live-wait", "5"], "--live-wait")):
        r = subprocess.run([*RIG, command, target, *extra], cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert option in r.stderr and "Traceback" not in r.stderr


def test_rig_test_streams_the_case_and_its_records(tmp_path: Path) -> None:
    """``rig test --live``: one server for the cases; the client gets the case's signals and its test
    records (steps, measurements, the case), each as the case's MCAP log holds it."""
    rig = RunningRig("sequences/emfs_fuel/feedback_loss.seq.yaml", "--clock", "wall", "--log-dir", str(tmp_path),
                     "--live", "127.0.0.1:0", command="test")
    client = Client.connect(rig.url)
    client.subscribe_all()
    client.read_until_closed()
    code, out, err = rig.finish()
    assert code == 0, out + err
    assert "1 client(s)" in out
    logs = list(tmp_path.glob("*.mcap"))
    assert len(logs) == 1
    _, logged = mcap_messages(logs[0])
    got = {(r.topic, r.log_time_ns, r.payload) for r in client.received}
    assert got <= logged
    topics = {r.topic for r in client.received}
    assert {"/test/steps", "/test/measurements", "/test/cases", "/signals/EMFS_Fuel"} <= topics, topics
    case = [json.loads(r.payload) for r in client.received if r.topic == "/test/cases"]
    assert case[-1]["verdict"] == "pass"


def test_records_the_stream_cannot_take_are_dropped_and_counted() -> None:
    """The stream never holds the loop: past ``max_pending`` records waiting for the loop's idle
    time, new ones are dropped and counted; the run goes on to its end and the report says how many.
    On a server shared by several runs (``rig test``'s cases) the report counts every run's drops."""
    from rig.clock import VirtualClock
    from rig.config import load_config
    from rig.live import LiveServer, LiveSink
    from rig.loop import Rig

    server = LiveServer(LiveAddress("127.0.0.1", 0), name="rig test")
    client: Client | None = None
    reader = None
    dropped = []
    try:
        for _ in range(2):
            sink = LiveSink(server=server)
            with Rig(load_config(ROOT / "configs/emfs_full.yaml"), clock=VirtualClock(), log_path=False,
                     sinks=[sink]) as rig:
                sink.max_pending = 3  # fewer than a cycle's records: some are dropped before the idle time comes
                if client is None:  # the server listens from the first run on; the client stays
                    client = Client.connect(server.url)
                    client.subscribe_all()
                    reader = threading.Thread(target=client.read_until_closed, daemon=True)
                    reader.start()
                    assert server.wait_for_client(30)
                result = rig.run(2_000_000_000)
            assert result.stats.cycles == 2000 and result.stats.stopped_by == "duration"
            dropped.append(server.report().dropped)
    finally:
        server.close()
    assert reader is not None and client is not None
    reader.join(30)
    report = server.report()
    assert 0 < dropped[0] < dropped[1] == report.dropped  # the second run's drops added to the first's
    assert f"{report.dropped} records dropped" in report.line()
    assert report.messages > 0 and len(client.received) <= report.messages


def test_live_wait_gives_a_client_the_whole_virtual_run(tmp_path: Path) -> None:
    """``--live-wait``: a virtual-time run waits for the first subscriber, so a client that connects
    after the server came up gets the run from its first cycle: every signal message of the log."""
    log = tmp_path / "run.mcap"
    rig = RunningRig("configs/emfs_fuel.yaml", "--log", str(log), "--live", "127.0.0.1:0", "--live-wait", "60",
                     "--live-backlog", "1000000")  # a client slower than the virtual run loses nothing
    client = Client.connect(rig.url)
    client.subscribe_all()
    client.read_until_closed()
    code, out, err = rig.finish()
    assert code == 0, out + err
    assert "live: waiting up to 60 s for a client" in out and "no client after" not in out, out
    _, logged = mcap_messages(log)
    fuel_logged = {m for m in logged if m[0] == "/signals/EMFS_Fuel"}
    fuel_got = {(r.topic, r.log_time_ns, r.payload) for r in client.received if r.topic == "/signals/EMFS_Fuel"}
    assert len(fuel_logged) == 3000 and fuel_got == fuel_logged  # 30 s at 100 Hz, all of it


def test_rig_test_live_wait_gives_a_client_every_case_in_virtual_time(tmp_path: Path) -> None:
    """``rig test --live-wait``: the cases in virtual time wait for the first subscriber before the
    first case, and the client gets each case whole: its signals and its test records, as its log."""
    rig = RunningRig("sequences/emfs_fuel/pla_steps.seq.yaml", "--log-dir", str(tmp_path), "--live", "127.0.0.1:0",
                     "--live-wait", "60", "--live-backlog", "1000000", command="test")
    client = Client.connect(rig.url)
    client.subscribe_all()
    client.read_until_closed()
    code, out, err = rig.finish()
    assert code == 0, out + err
    assert "live: waiting up to 60 s for a client" in out and "no client after" not in out
    logs = sorted(tmp_path.glob("*.mcap"))
    assert len(logs) == 3  # pla_deg 30, 60, 90
    logged: set[tuple[str, int, bytes]] = set()
    for path in logs:
        logged |= mcap_messages(path)[1]
    got = {(r.topic, r.log_time_ns, r.payload) for r in client.received}
    wanted = {m for m in logged if m[0] in ("/signals/EMFS_Fuel", "/test/steps", "/test/cases")}
    assert wanted and wanted <= got, len(wanted - got)
    cases = [json.loads(r.payload) for r in client.received if r.topic == "/test/cases"]
    assert [c["verdict"] for c in cases] == ["pass"] * 3


def test_rig_test_live_wait_gives_a_late_rigs_channels_their_whole_case(tmp_path: Path) -> None:
    """Two rigs in one ``rig test --live-wait``: the second one's channels are advertised only when
    its case is built (the server listens with the first's). The case waits for the watching client
    to subscribe them, so the client gets that case from its first cycle too."""
    rig = RunningRig("sequences/emfs_fuel/feedback_loss.seq.yaml", "sequences/fhev_engine_start/nominal.seq.yaml",
                     "--log-dir", str(tmp_path), "--live", "127.0.0.1:0", "--live-wait", "60",
                     "--live-backlog", "1000000", command="test")
    client = Client.connect(rig.url)
    client.subscribes_new = True
    client.subscribe_all()
    assert "/signals/VCU_Status" not in client.first_advertise  # the FHEV rig's: advertised late
    client.read_until_closed()
    code, out, err = rig.finish()
    assert code == 0, out + err
    fhev = mcap_messages(tmp_path / "fhev_engine_start.mcap")[1]
    wanted = {m for m in fhev if m[0] in ("/signals/VCU_Status", "/signals/ECM_Engine", "/test/steps")}
    got = {(r.topic, r.log_time_ns, r.payload) for r in client.received}
    assert wanted and wanted <= got, f"{len(wanted - got)} of {len(wanted)} missing"


def test_live_wait_without_a_client_runs_after_the_wait(tmp_path: Path) -> None:
    r = subprocess.run([*RIG, "run", "configs/emfs_fuel.yaml", "--no-log", "--live", "127.0.0.1:0", "--live-wait",
                        "0.5", "-q"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "live: no client after 0.5 s; running" in r.stdout
