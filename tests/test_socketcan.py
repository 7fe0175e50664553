"""The rig on real SocketCAN: vcan0 in a real Linux kernel.

Deselected by default (marker ``socketcan``). Run them with ``tests/socketcan/run-in-vm``: natively
where vcan0 exists (``modprobe vcan``, then ``ip link add dev vcan0 type vcan``, ``ip link set
vcan0 mtu 72 up``), else in a QEMU VM with a Debian kernel (see tests/socketcan/README.md). Every
test skips, with the reason, where there is no vcan0. Timeouts are generous and checks loose in
time: in the VM (TCG emulation) importing the rig takes seconds and the 1 ms loop runs late.

* the EMFS fuel loop's plant and ECU roles as separate processes over vcan0, verdicts as in the
  virtual-bus run (tests/test_two_process.py does the same over udp_multicast). The ECU process
  starts first and the plant joins once DECU frames are on the bus, so slow start-ups cannot make
  them miss each other; the verdicts are read at the scenario's t = 5 s (the plant's own loop
  time, which lags the wall clock when the emulated VM cannot hold the 1 ms loop) and the RX
  timeouts across processes are widened to RX_TIMEOUT_FACTOR cycles;
* kernel RX filters from the DBC, own-message reception off, error frames and CAN FD frames;
* can-utils interop: ``candump -L`` captures the rig's frames and they decode with the DBC;
  frames sent with ``cansend`` (built with rig.codec + rig.e2e) reach the ECU's node;
* a real-ECU stand-in: the ECU process is SIGKILLed mid-run, the plant notices the RX timeouts
  and runs on for its configured duration.
"""

from __future__ import annotations

import contextlib
import json
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import can
import pytest
import yaml
from vcan import CANFD_MTU, CHANNEL, vcan0_missing, vcan0_mtu

from rig.bus import RigBus, filters_for, open_bus
from rig.clock import make_clock
from rig.codec import compile_database
from rig.config import load_config
from rig.dbc import load_dbc
from rig.e2e import E2EReceiver, E2ETransmitter, e2e_spec
from rig.log.reader import iter_messages, read_info, read_metadata
from rig.loop import Rig
from rig.view import RigView

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "emfs_fuel.yaml"
DBC = ROOT / "dbc" / "agt1500_emfs.dbc"
BUS = f"socketcan:{CHANNEL}"
PROCESS_TIMEOUT_S = 300.0  # a rig process under emulation: ~5-15 s of imports, then its duration
#: RX timeouts of the cross-process runs, in cycle times (the config's are 3). Processes on a shared
#: machine, and far more in the emulated VM, see scheduling hiccups of 50-500 ms in wall time;
#: the virtual-time tests hold the config's own timeouts (tests/test_vcu_engine_start.py does
#: the same over udp_multicast).
RX_TIMEOUT_FACTOR = 50

pytestmark = pytest.mark.socketcan

@pytest.fixture(autouse=True)
def _vcan0() -> None:
    reason = vcan0_missing()
    if reason is not None:
        pytest.skip(reason)


@pytest.fixture
def fd_vcan0() -> None:
    mtu = vcan0_mtu()
    if mtu != CANFD_MTU:
        pytest.skip(
            f"{CHANNEL} has mtu {mtu}, not {CANFD_MTU}: no CAN FD (ip link set {CHANNEL} mtu 72)"
        )


@pytest.fixture
def can_utils() -> None:
    missing = [tool for tool in ("candump", "cansend") if shutil.which(tool) is None]
    if missing:
        pytest.skip(f"can-utils missing ({', '.join(missing)}): apt-get install can-utils")


# -- helpers -------------------------------------------------------------------------------------
def wall_config(tmp_path: Path) -> Path:
    """configs/emfs_fuel.yaml with RX timeouts of RX_TIMEOUT_FACTOR cycles and ``overrun:
    catch_up`` (an emulated CPU overruns all the time: under ``skip`` its runs would drop cycles,
    and frame counts and tracking would measure the emulator), written to tmp_path."""
    doc = yaml.safe_load(CONFIG.read_text())
    doc["dbc"] = [str((CONFIG.parent / path).resolve()) for path in doc["dbc"]]
    doc["rx_timeout_factor"] = RX_TIMEOUT_FACTOR
    doc["overrun"] = "catch_up"
    path = tmp_path / CONFIG.name
    path.write_text(yaml.safe_dump(doc))
    return path


def rig_command(config: Path, role: str, duration_s: float, log: Path) -> list[str]:
    return [
        sys.executable, "-m", "rig", "run", str(config), "--role", role, "--clock", "wall",
        "--bus", BUS, "--duration", str(duration_s), "--log", str(log),
    ]  # fmt: skip


def start(argv: list[str], out: Path) -> subprocess.Popen[bytes]:
    with out.open("wb") as f:
        return subprocess.Popen(
            argv, cwd=str(ROOT), stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
        )


def finish(proc: subprocess.Popen[bytes], out: Path, timeout: float = PROCESS_TIMEOUT_S) -> str:
    """Wait for *proc* (killed after *timeout*); its output."""
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    return out.read_text(errors="replace")


def node_values_at(
    path: Path, node: str, t_s: float, start_ns: int | None = None
) -> dict[str, float]:
    """The node's logged values at ``t_s`` after *start_ns* (default: the start of its log), as
    in test_two_process.py. Logs of wall-clock runs on one machine share the time base."""
    if start_ns is None:
        start_ns = read_info(path).start_ns
    assert start_ns is not None
    last: dict[str, float] = {}
    for _, log_ns, msg in iter_messages(path, [f"/nodes/{node}"]):
        if log_ns - start_ns > t_s * 1e9:
            break
        last = msg
    return last


def wait_for_output(proc: subprocess.Popen[bytes], out: Path, line_start: str,
                    timeout: float = PROCESS_TIMEOUT_S) -> None:
    """Return once a line of *proc*'s output file *out* starts with *line_start*."""
    deadline = time.monotonic() + timeout
    while not any(x.startswith(line_start) for x in out.read_text(errors="replace").splitlines()):
        assert proc.poll() is None, f"the process ended (exit code {proc.returncode}) first:\n{out.read_text()[-3000:]}"
        assert time.monotonic() < deadline, f"no line {line_start!r} in {timeout} s"
        time.sleep(0.2)


def frame_watch(messages: list[str]) -> RigBus:
    """A bus on vcan0 that receives only the DBC messages *messages*: open it before the process
    that sends them starts, so a starved test process cannot miss their whole run."""
    db = load_dbc(DBC)
    return open_bus(
        BUS, can_filters=filters_for((db.get_message_by_name(n).frame_id, False) for n in messages)
    )


def wait_for_frames(
    proc: subprocess.Popen[bytes],
    messages: list[str],
    timeout: float = PROCESS_TIMEOUT_S,
    watch: RigBus | None = None,
) -> None:
    """Return once a frame of each DBC message in *messages* was on vcan0 (while *proc* runs), on
    *watch* (a `frame_watch` opened before *proc* started) or on a watcher opened now."""
    db = load_dbc(DBC)
    wanted = {db.get_message_by_name(name).frame_id: name for name in messages}
    seen: set[int] = set()
    deadline = time.monotonic() + timeout
    with contextlib.ExitStack() as stack:
        bus = watch if watch is not None else stack.enter_context(frame_watch(messages))
        while seen != set(wanted):
            msg = bus.recv(0.5)  # frames already queued count, even if the process ended since
            if msg is not None:
                seen.add(msg.arbitration_id)
                continue
            assert proc.poll() is None, f"the process ended (exit code {proc.returncode}) first"
            assert time.monotonic() < deadline, (
                f"no {', '.join(wanted[i] for i in set(wanted) - seen)} in {timeout} s"
            )


def node_values_at_sim(path: Path, node: str, t_s: float) -> tuple[int, dict[str, float]]:
    """(log time, values) of the node's sample at simulated time ``t_s``: samples are logged every
    ``log.nodes_every_ms`` of the loop's own time, which in a loop running late (the plant in the
    emulated VM) lags the wall-clock log time."""
    every_s = load_config(CONFIG).log.nodes_every_ns / 1e9
    index = round(t_s / every_s)
    for i, (_, log_ns, msg) in enumerate(iter_messages(path, [f"/nodes/{node}"])):
        if i == index:
            return log_ns, msg
    raise AssertionError(f"{path.name}: no /nodes/{node} sample {index} (t = {t_s} s)")


def events(path: Path) -> list[tuple[int, dict[str, Any]]]:
    return [(log_ns, msg) for _, log_ns, msg in iter_messages(path, ["/rig/events"])]


def run_stats(path: Path) -> dict[str, Any]:
    """The run's final statistics (RunStats.summary), from the log's metadata."""
    return {k: json.loads(v) for k, v in read_metadata(path)["run_stats"].items()}


def wall_rig(roles: list[str], log: Path | bool) -> Rig:
    """The shipped config on vcan0 in wall time, catching up on overruns (see wall_config)."""
    config = load_config(CONFIG)
    config.overrun = "catch_up"
    return Rig(config, roles=roles, clock=make_clock("wall"), bus=BUS, log_path=log)


def dbc_ids(receiver: str) -> set[tuple[int, bool]]:
    """(frame id, extended) of the DBC messages *receiver* reads."""
    db = load_dbc(DBC)
    return {(m.frame_id, m.is_extended_frame) for m in db.messages if receiver in m.receivers}


def raw_arrivals(bus: RigBus, quiet_s: float = 0.5) -> list[can.Message]:
    """Everything the kernel delivers to the socket (python-can's own recv, no Python filtering),
    until nothing comes for *quiet_s*."""
    frames: list[can.Message] = []
    while True:
        msg = bus.raw.recv(timeout=quiet_s)
        if msg is None:
            return frames
        frames.append(msg)


def frame(
    ident: int, extended: bool = False, data: bytes = b"\x01\x02\x03\x04\x05\x06\x07\x08"
) -> can.Message:
    return can.Message(arbitration_id=ident, is_extended_id=extended, data=data)


# -- two processes over vcan0 --------------------------------------------------------------------
def test_plant_and_ecu_processes_close_the_loop_over_vcan0(tmp_path: Path) -> None:
    # the ECU is on the bus first, as on a bench; the plant (whose operator profile is the
    # scenario's time line) starts once DECU frames arrive, runs its 6 s, then the ECU is stopped
    # with SIGINT (the rig ends the cycle, closes its log and exits 130: an interrupted run never
    # exits 0). So slow imports in the VM cannot make the two miss each other.
    plant_log, ecu_log = tmp_path / "plant.mcap", tmp_path / "ecu.mcap"
    # the values are read at the scenario's t = 5 s by node sample index: every cycle must run
    # (wall_config catches up)
    config = wall_config(tmp_path)
    ecu = start(rig_command(config, "ecu", 600, ecu_log), tmp_path / "ecu.out")
    try:
        wait_for_frames(ecu, ["DECU_FuelCmd"])
        plant = start(rig_command(config, "plant", 6, plant_log), tmp_path / "plant.out")
        plant_out = finish(plant, tmp_path / "plant.out")
        ecu.send_signal(signal.SIGINT)
    finally:
        ecu_out = finish(ecu, tmp_path / "ecu.out", 60)
    for proc, text, code in ((plant, plant_out, 0), (ecu, ecu_out, 130)):
        assert proc.returncode == code, text[-3000:]
        assert "on socketcan:vcan0" in text
    at_ns, fms = node_values_at_sim(plant_log, "fms", 5.0)  # the scenario's t = 5 s
    decu = node_values_at(ecu_log, "decu", 0.0, at_ns)  # the ECU at the same instant
    stats = {role: run_stats(log) for role, log in (("plant", plant_log), ("ecu", ecu_log))}
    print("lateness:", {role: s["lateness_us"] for role, s in stats.items()})

    # the virtual-bus run of the same config (both roles in one process, virtual time)
    virtual_log = tmp_path / "virtual.mcap"
    with Rig(load_config(CONFIG), clock=make_clock("virtual"), log_path=virtual_log) as rig:
        rig.run(6_000_000_000)
    v_fms = node_values_at(virtual_log, "fms", 5.0)
    v_decu = node_values_at(virtual_log, "decu", 5.0)
    # the verdicts: PLA 10 deg -> 180 PPH ground idle, no fault (as in test_two_process.py)
    assert v_decu["demand_pph"] == pytest.approx(180.0) and v_decu["fault"] == 0
    assert decu["demand_pph"] == pytest.approx(v_decu["demand_pph"])
    assert fms["flow_pph"] == pytest.approx(v_fms["flow_pph"], abs=2.0)
    assert fms["flow_pph"] == pytest.approx(180.0, abs=2.0)
    assert decu["fault"] == v_decu["fault"] == 0 and decu["mode"] == v_decu["mode"] == 1
    for role, log in (("plant", plant_log), ("ecu", ecu_log)):
        counts = {c.topic: c.count for c in read_info(log).channels}
        assert counts["/can/rx"] > 500 and counts["/can/tx"] > 500
        assert stats[role]["decode_errors"] == 0 and "CRC_ERROR" not in stats[role]["e2e_errors"]
    assert stats["plant"]["stopped_by"] == "duration" and stats["ecu"]["stopped_by"] == "SIGINT"


# -- kernel filters, own messages, error and FD frames -------------------------------------------
def test_kernel_rx_filters_from_the_dbc_really_filter() -> None:
    wanted = dbc_ids("EMFS")  # what the EMFS (the plant) reads: DECU_ActuatorCmd, DECU_FuelCmd
    everything = {(m.frame_id, m.is_extended_frame) for m in load_dbc(DBC).messages}
    assert wanted and wanted < everything
    others = [(0x000, False), (0x7FF, False), (0x102, True), (0x1FFFFFFF, True), (0x55, False)]
    with open_bus(BUS) as tx, open_bus(BUS) as rx:
        rx.set_filters(filters_for(wanted))
        assert rx.kernel_filtering
        for ident, extended in [*sorted(everything), *others]:
            tx.send(frame(ident, extended))
        got = raw_arrivals(rx)  # below RigBus: what the kernel let through
        assert sorted((m.arbitration_id, m.is_extended_id) for m in got) == sorted(wanted)

        rx.set_filters([])  # receive nothing
        for ident, extended in [*sorted(everything), *others]:
            tx.send(frame(ident, extended))
        time.sleep(0.3)
        assert rx.drain() == []
        assert [m.arbitration_id for m in raw_arrivals(rx, 0.2)] in ([], [0x1FFFFFFF])

        rx.set_filters(None)  # everything again
        for ident, extended in others:
            tx.send(frame(ident, extended))
        got = raw_arrivals(rx)
        assert [(m.arbitration_id, m.is_extended_id) for m in got] == others


def test_own_messages_are_not_received_unless_asked() -> None:
    with open_bus(BUS) as a, open_bus(BUS) as b, open_bus(BUS, receive_own_messages=True) as c:
        a.send(frame(0x123))
        c.send(frame(0x124))
        time.sleep(0.3)
        # (python-can marks every frame sent on this host is_rx=False: MSG_DONTROUTE)
        assert [m.arbitration_id for m in a.drain()] == [0x124]  # default: not its own 0x123
        assert [m.arbitration_id for m in b.drain()] == [0x123, 0x124]
        assert [m.arbitration_id for m in c.drain()] == [0x123, 0x124]  # asked: its own 0x124 too


def test_error_frames_pass_the_kernel_filters_and_reach_the_rig() -> None:
    error = can.Message(
        arbitration_id=0x004,  # CAN_ERR_CRTL: controller problems
        is_error_frame=True,
        data=bytes([0, 0x04, 0, 0, 0, 0, 0, 0]),  # CAN_ERR_CRTL_RX_WARNING
    )
    with open_bus(BUS) as tx, open_bus(BUS, can_filters=filters_for(dbc_ids("EMFS"))) as rx:
        assert rx.kernel_filtering
        tx.send(error)
        got = rx.recv(2.0)
        assert got is not None and got.is_error_frame and got.arbitration_id == 0x004
        assert bytes(got.data) == bytes(error.data)

    # the rig's loop counts it (and logs an error_frame event), with the role's kernel filters set
    with wall_rig(["plant"], False) as rig:
        sender = threading.Timer(0.5, lambda: _send_once(error))
        sender.start()
        try:
            result = rig.run(1_500_000_000)
        finally:
            sender.join()
    assert result.stats.error_frames == 1


def _send_once(msg: can.Message) -> None:
    with open_bus(BUS) as tx:
        tx.send(msg)


def test_can_fd_frames_pass_through(fd_vcan0: None) -> None:
    payload = bytes(range(64))
    with (
        open_bus(f"{BUS} fd=true") as tx,
        open_bus(BUS, fd=True) as rx,
        open_bus(BUS) as classic,
    ):
        assert tx.is_fd and rx.is_fd and not classic.is_fd
        tx.send(
            can.Message(
                arbitration_id=0x18DAF110,
                is_extended_id=True,
                data=payload,
                is_fd=True,
                bitrate_switch=True,
            )
        )
        tx.send(can.Message(arbitration_id=0x321, data=b"\xaa" * 8))  # classic on the FD socket
        got = [rx.recv(2.0), rx.recv(2.0)]
        assert got[0] is not None and got[0].is_fd and got[0].bitrate_switch
        assert got[0].arbitration_id == 0x18DAF110 and bytes(got[0].data) == payload
        assert got[1] is not None and not got[1].is_fd and got[1].arbitration_id == 0x321
        # a classic socket never sees the FD frame, only the classic one
        assert [m.arbitration_id for m in raw_arrivals(classic, 0.3)] == [0x321]


# -- can-utils interop -----------------------------------------------------------------------------
_CANDUMP_LINE = re.compile(
    r"\((?P<ts>\d+\.\d+)\) (?P<bus>\S+) (?P<id>[0-9A-F]+)#(?P<data>[0-9A-F]*)$"
)


def candump_frames(text: str) -> list[tuple[int, bool, bytes]]:
    frames = []
    for line in text.splitlines():
        match = _CANDUMP_LINE.match(line.strip())
        if match is not None and match["bus"] == CHANNEL:
            frames.append(
                (int(match["id"], 16), len(match["id"]) == 8, bytes.fromhex(match["data"]))
            )
    return frames


class Candump:
    """A running ``candump -L vcan0`` and the lines it printed so far."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            ["candump", "-L", CHANNEL], stdout=subprocess.PIPE, text=True, bufsize=1
        )
        self.lines: list[str] = []
        self.probed = threading.Event()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line)
            if " 7AB#" in line:
                self.probed.set()

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.reader.join(timeout=10)


@pytest.fixture
def candump() -> Iterator[Candump]:
    """``candump -L vcan0`` running and verifiably capturing (a probe frame 0x7AB came back)."""
    dump = Candump()
    try:
        with open_bus(BUS) as probe:
            deadline = time.monotonic() + 60
            while not dump.probed.is_set() and time.monotonic() < deadline:
                probe.send(frame(0x7AB, data=b"probe"))
                dump.probed.wait(0.5)
        assert dump.probed.is_set(), "candump captured nothing within 60 s"
        yield dump
    finally:
        dump.stop()


def test_candump_captures_the_rigs_frames_and_they_decode_with_the_dbc(
    can_utils: None, candump: Candump, tmp_path: Path
) -> None:
    log = tmp_path / "plant.mcap"
    with wall_rig(["plant"], log) as rig:
        rig.run(2_000_000_000)
    time.sleep(1.0)  # let candump print the last frames
    dumped = [f for f in candump_frames("".join(candump.lines)) if f[0] != 0x7AB]
    db = load_dbc(DBC)  # a cantools Database
    compiled = compile_database(load_dbc(DBC))
    by_name: dict[str, list[dict[str, Any]]] = {}
    receivers: dict[int, E2EReceiver] = {}
    statuses: Counter[str] = Counter()
    for ident, extended, data in dumped:
        assert not extended
        message = db.get_message_by_frame_id(ident)  # KeyError: a frame not in the DBC
        decoded: dict[str, Any] = dict(db.decode_message(ident, data, decode_choices=False))  # type: ignore[arg-type]
        cm = compiled.get_message_by_name(message.name)
        assert cm.decode(data) == pytest.approx(decoded)  # the rig's codec agrees with cantools
        if ident not in receivers:
            spec = e2e_spec(cm)
            assert spec is not None
            receivers[ident] = E2EReceiver(cm, spec)
        statuses[receivers[ident].check(data).name] += 1
        by_name.setdefault(message.name, []).append(decoded)
    # the plant role sends EMFS_Fuel (fms) and RIG_Operator (operator) and its rest bus
    assert set(by_name) == {"EMFS_Fuel", "RIG_Operator", "EMFS_Actuators", "EMFS_Supply"}
    assert set(statuses) <= {"OK", "INITIAL"} and statuses["INITIAL"] == 4
    assert len(by_name["EMFS_Fuel"]) >= 150  # 10 ms cycle, 2 s
    assert all(d["SupplyPressure"] == pytest.approx(9.0) for d in by_name["EMFS_Supply"])
    assert all(d["IGV_Position"] == pytest.approx(30.0) for d in by_name["EMFS_Actuators"])
    assert by_name["RIG_Operator"][0]["PowerLeverAngle"] == pytest.approx(10.0)
    assert by_name["RIG_Operator"][-1]["EngineRunRequest"] == 1
    # exactly the frames the rig logged as sent, in order
    sent = [(m["id"], m["extended"], m["data"]) for _, _, m in iter_messages(log, ["/can/tx"])]
    assert dumped == sent


def test_cansend_frames_reach_the_rigs_nodes(can_utils: None, tmp_path: Path) -> None:
    compiled = compile_database(load_dbc(DBC))
    operator = compiled.get_message_by_name("RIG_Operator")
    spec = e2e_spec(operator)
    assert spec is not None
    protect = E2ETransmitter(operator, spec)
    frames = [protect.encode({"PowerLeverAngle": 42.0, "EngineRunRequest": 1}) for _ in range(60)]
    run_s, send_until_s = 6.0, 4.0  # cansend stops 2 s before the rig: its RX timeout must fire
    sent: list[bytes] = []

    def send_all(t0: float) -> None:
        time.sleep(0.5)
        for data in frames:
            if time.monotonic() - t0 > send_until_s:
                break
            subprocess.run(
                ["cansend", CHANNEL, f"{operator.frame_id:03X}#{data.hex().upper()}"], check=True
            )
            sent.append(data)
            time.sleep(
                0.01
            )  # RIG_Operator: 20 ms cycle; one cansend takes a few ms (more in the VM)

    log = tmp_path / "ecu.mcap"
    # cansend is a process per frame: under emulation frames come 50-300 ms apart, not every
    # 20 ms. The bench's E2E settings for such a sender: valid from the first OK frame
    config = wall_config(tmp_path)
    doc = yaml.safe_load(config.read_text())
    doc["e2e"] = {"messages": {"RIG_Operator": {"min_ok_state_init": 1, "min_ok_state_valid": 1}}}
    config.write_text(yaml.safe_dump(doc))
    with Rig(load_config(config), roles=["ecu"], clock=make_clock("wall"), bus=BUS, log_path=log) as rig:
        sender = threading.Thread(target=send_all, args=(time.monotonic(),))
        sender.start()
        try:
            result = rig.run(int(run_s * 1e9))
        finally:
            sender.join()
    assert len(sent) >= 10, f"only {len(sent)} frames sent with cansend in {send_until_s} s"
    rx = [m for _, _, m in iter_messages(log, ["/can/rx"]) if m["id"] == operator.frame_id]
    assert [m["data"] for m in rx] == sent  # every cansend frame arrived, unchanged
    # every frame after the first accepted: OK, or OK_SOME_LOST / SYNC where a cansend came late
    e2e = result.stats.e2e
    assert result.stats.e2e_errors() == {} and e2e["INITIAL"] == 1, e2e
    assert e2e["OK"] + e2e["OK_SOME_LOST"] + e2e["SYNC"] == len(sent) - 1, e2e
    decoded = [m for _, _, m in iter_messages(log, ["/signals/RIG_Operator"])]
    assert len(decoded) == len(sent)  # passed E2E and decoded: logged as received signals
    assert all(
        d["PowerLeverAngle"] == pytest.approx(42.0) and d["EngineRunRequest"] == 1 for d in decoded
    )
    decu = [m for _, _, m in iter_messages(log, ["/nodes/decu"])]
    assert 1 in {m["mode"] for m in decu}  # RUN: the run request arrived
    # the demand ramps towards the PLA 42 deg schedule point (416 PPH), above the 180 PPH that an
    # invalid PLA would hold it at
    assert max(m["demand_pph"] for m in decu) > 200.0
    kinds = [(e["kind"], e.get("message")) for _, e in events(log)]
    assert ("timeout", "RIG_Operator") in kinds  # and the rig noticed when cansend stopped


PLANT_PERIOD_US = 2000


# -- a real ECU stand-in: killed mid-run -----------------------------------------------------------
def test_plant_notices_a_killed_ecu_and_runs_on(tmp_path: Path) -> None:
    plant_s = 15.0  # long enough for a starved test process (emulated CPUs) to watch it run
    plant_log, ecu_log = tmp_path / "plant.mcap", tmp_path / "ecu.mcap"
    db = load_dbc(DBC)
    fuel_cmd, fuel = db.get_message_by_name("DECU_FuelCmd"), db.get_message_by_name("EMFS_Fuel")
    config = wall_config(tmp_path)
    # a 2 ms base period: under emulation (TCG) a 1 ms plant falls behind its schedule for good
    # (0.8x real time) and, racing to catch up with the ECU, starves the test process of its CPU
    doc = yaml.safe_load(config.read_text())
    doc["period_us"] = PLANT_PERIOD_US
    config.write_text(yaml.safe_dump(doc))
    ecu = start(rig_command(config, "ecu", 600, ecu_log), tmp_path / "ecu.out")
    try:
        wait_for_frames(ecu, ["DECU_FuelCmd"])
        plant = start(rig_command(config, "plant", plant_s, plant_log), tmp_path / "plant.out")
        try:
            # running once its header is out; then the loop closes for a while
            wait_for_output(plant, tmp_path / "plant.out", "  role plant:")
            time.sleep(3.0)
            assert plant.poll() is None and ecu.poll() is None
            kill_ns = time.time_ns()
            ecu.send_signal(signal.SIGKILL)
            ecu.wait(timeout=30)
            time.sleep(2.0)  # the plant runs on without the ECU
        finally:
            out = finish(plant, tmp_path / "plant.out")
    finally:
        if ecu.poll() is None:
            ecu.kill()
            ecu.wait()
    assert ecu.returncode == -signal.SIGKILL
    assert plant.returncode == 0, out[-3000:]
    # the plant runs on: it sent EMFS_Fuel after the kill and received no DECU_FuelCmd (0.5 s on)
    tx_after = [ns for _, ns, m in iter_messages(plant_log, ["/can/tx"]) if m["id"] == fuel.frame_id and ns > kill_ns]
    rx_after = [ns for _, ns, m in iter_messages(plant_log, ["/can/rx"])
                if m["id"] == fuel_cmd.frame_id and ns > kill_ns + 500_000_000]
    assert len(tx_after) > 20 and rx_after == [], (len(tx_after), len(rx_after))

    timeouts = [(ns, e) for ns, e in events(plant_log) if e["kind"] == "timeout" and ns > kill_ns]
    assert [e["message"] for _, e in timeouts] == ["DECU_FuelCmd"], timeouts
    assert not [e for ns, e in events(plant_log) if e["kind"] == "timeout_end" and ns > kill_ns]
    stats = run_stats(plant_log)
    assert stats["timeouts"] >= 1 and stats["stopped_by"] == "duration"
    assert stats["cycles"] == int(plant_s * 1e6 / PLANT_PERIOD_US)  # its whole configured duration
    # EMFS_Fuel went on being sent until the end of the plant's run; the killed ECU's own log is
    # incomplete (no summary): not read
    last_tx = max(
        ns for _, ns, m in iter_messages(plant_log, ["/can/tx"]) if m["id"] == fuel.frame_id
    )
    assert last_tx > timeouts[0][0]


STALL_S = 1.5  # longer than the RX timeout of DECU_FuelCmd here (50 cycles of 10 ms)


def _stalled_plant_run(tmp_path: Path, config: Path, overrun: str) -> tuple[Any, Path, list[int]]:
    """The plant role on vcan0 for 4 s with ``overrun``; its loop blocks for STALL_S 2 s in."""
    doc = yaml.safe_load(config.read_text())
    doc["overrun"] = overrun
    plant_config = tmp_path / f"plant_{overrun}.yaml"
    plant_config.write_text(yaml.safe_dump(doc))
    plant_log = tmp_path / f"plant_{overrun}.mcap"
    stalled: list[int] = []

    def stall(view: RigView) -> None:
        if view.cycle >= 1000 and not stalled:  # 2 s into the run
            stalled.append(view.cycle)
            time.sleep(STALL_S)

    rig = Rig(load_config(plant_config), roles=["plant"], clock=make_clock("wall"), bus=BUS, log_path=plant_log)
    rig.add_hook(stall)
    with rig:
        result = rig.run(4_000_000_000)
    return result, plant_log, stalled


def test_a_stall_of_the_plant_is_no_timeout_of_the_ecu(tmp_path: Path) -> None:
    """The plant's loop blocks for 1.5 s while the ECU process goes on sending on vcan0: the frames
    queued meanwhile carry the kernel's receive stamps, so no RX timeout is declared (before issue 13
    the loop took them as received after the stall and timed DECU_FuelCmd out), under both overrun
    policies; with ``skip`` the missed cycles are dropped and logged as one overrun event, with
    ``catch_up`` none is dropped. The two plant runs, one after the other, face the same ECU process
    (its start-up under emulation is most of such a test's time)."""
    config = wall_config(tmp_path)
    doc = yaml.safe_load(config.read_text())
    doc["period_us"] = PLANT_PERIOD_US
    config.write_text(yaml.safe_dump(doc))
    ecu = start(rig_command(config, "ecu", 600, tmp_path / "ecu.mcap"), tmp_path / "ecu.out")
    try:
        wait_for_frames(ecu, ["DECU_FuelCmd"])
        runs = {overrun: _stalled_plant_run(tmp_path, config, overrun) for overrun in ("skip", "catch_up")}
        assert ecu.poll() is None  # the ECU ran all along
    finally:
        ecu.kill()
        ecu.wait()
    for overrun, (result, plant_log, stalled) in runs.items():
        st = result.stats
        assert stalled, f"{overrun}: the stall hook never ran"
        timeouts = [e for _, e in events(plant_log) if e["kind"] == "timeout"]
        assert st.timeouts == 0 and not timeouts, (overrun, timeouts)
        if overrun == "skip":
            # the stall is its own event (stalls of 20 ms or more always are; under emulation the
            # plant also skips a few cycles now and then, rate-limited)
            skips = [e["skipped"] for _, e in events(plant_log) if e["kind"] == "overrun"]
            assert max(skips) >= 0.9 * STALL_S * 1e6 / PLANT_PERIOD_US, skips
            assert st.cycles_skipped >= 0.9 * STALL_S * 1e6 / PLANT_PERIOD_US
        else:
            assert st.cycles_skipped == 0


def _frames_for(bus: RigBus, seconds: float) -> list[can.Message]:
    frames: list[can.Message] = []
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        msg = bus.recv(left)
        if msg is not None:
            frames.append(msg)
    return frames


# -- a test sequence against an ECU process ------------------------------------------------------
def test_a_sequence_runs_as_plant_role_against_the_ecu_process(tmp_path: Path) -> None:
    """HIL shape on real SocketCAN: the DECU as its own process on vcan0, the sequence's plant role
    in `rig test --role plant`; the verdict is the one-process run's (PASS: the flow tracks the
    DECU's demand across the two processes)."""
    import xml.etree.ElementTree as ET

    junit = tmp_path / "hil.xml"
    config = wall_config(tmp_path)
    ecu = start(rig_command(config, "ecu", 600, tmp_path / "ecu.mcap"), tmp_path / "ecu.out")
    try:
        wait_for_frames(ecu, ["DECU_FuelCmd"])
        # the shipped PLA-step sequence on this run's config (RX timeouts of RX_TIMEOUT_FACTOR
        # cycles: the emulated VM's hiccups), one point of its grid
        text = (ROOT / "sequences" / "emfs_fuel" / "pla_steps.seq.yaml").read_text()
        text = text.replace("rig: ../../configs/emfs_fuel.yaml", f"rig: {config}").replace(
            "[30, 60, 90]", "[30]"
        )
        seq = tmp_path / "pla_steps.seq.yaml"
        seq.write_text(text)
        test = start(
            [
                sys.executable,
                "-m",
                "rig",
                "test",
                str(seq),
                "--role",
                "plant",
                "--bus",
                BUS,
                "--clock",
                "wall",
                "--junit",
                str(junit),
                "-q",
            ],
            tmp_path / "test.out",
        )
        out = finish(test, tmp_path / "test.out")
        ecu.send_signal(signal.SIGINT)
    finally:
        finish(ecu, tmp_path / "ecu.out", 60)
    assert test.returncode == 0, out[-3000:]
    case = ET.parse(junit).getroot().find("testsuite/testcase")
    assert case is not None and case.find("failure") is None and case.find("error") is None
