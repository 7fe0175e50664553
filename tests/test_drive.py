"""Driving a rig: a run plan printed and inspected without running, run(until) continued, step and
cycles, hooks that see a read-only view and stop the run, an observer role, sinks (a memory sink sees
what the MCAP file holds), node port metadata in the log, Ctrl-C -> exit 130 with a complete log."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import can
import pytest
import yaml
from emfs_config import emfs

from rig.binding import plan_run
from rig.cli import main
from rig.clock import VirtualClock
from rig.config import load_config
from rig.e2e import E2ETransmitter, e2e_spec
from rig.errors import ConfigError, RunError
from rig.log.reader import iter_frames, iter_messages, read_info, read_metadata
from rig.loop import Rig
from rig.sinks import MemorySink
from rig.view import RigView

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
RIG_CONFIGS = [c for c in CONFIGS if not c.name.endswith(".plot.yaml")]
EMFS = ROOT / "configs" / "emfs_fuel.yaml"
MS = 1_000_000


# ---------------------------------------------------------------------------------- plan
@pytest.mark.parametrize("config", RIG_CONFIGS, ids=[c.stem for c in RIG_CONFIGS])
def test_plan_of_each_shipped_config_prints(config: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(config), "--describe"]) == 0
    out = capsys.readouterr().out
    plan = plan_run(load_config(config))
    assert out.strip() == plan.describe()
    for role in plan.roles:
        assert f"role {role.name}:" in out
        for node in role.nodes:
            assert f"node {node.name}: {node.model}" in out
            for o in node.outputs:
                assert f"out {o.port} [{o.unit}] -> {o.ref}" in out
        for tx in role.tx:
            assert f"tx {tx.name} 0x{tx.message.frame_id:X}" in out


def test_plan_binds_ports_messages_and_timeouts_without_running() -> None:
    plan = plan_run(load_config(EMFS))
    ecu = plan.role("ecu")
    decu = plan.node("decu")
    assert decu.every == 10 and decu.period_ns == 10 * MS
    pla = next(i for i in decu.inputs if i.port == "pla_deg")
    assert str(pla.ref) == "RIG_Operator.PowerLeverAngle" and pla.unit == "deg" and pla.source == "rx"
    cmd = next(o for o in decu.outputs if o.port == "command_v")
    assert (cmd.minimum, cmd.maximum) == (0.0, 10.0)
    rx = {x.name: x for x in ecu.rx}
    assert rx["RIG_Operator"].timeout_ns == 60 * MS and rx["RIG_Operator"].local
    assert rx["RIG_Operator"].e2e is not None and rx["RIG_Operator"].e2e.data_id == 0x1301
    assert [t.name for t in ecu.tx] == ["DECU_ActuatorCmd", "DECU_FuelCmd", "DECU_Status"]
    assert plan.summary()["ecu"]["expects_local"] == ["EMFS_Fuel", "RIG_Operator"]
    # only the plant role: the DECU's messages are expected from outside
    alone = plan_run(load_config(EMFS), roles=["plant"])
    assert alone.summary()["plant"]["expects_outside"] == ["DECU_FuelCmd"]


@pytest.mark.parametrize(("kw", "text"), [
    ({"roles": ["plant", "plant"]}, 'role "plant" is asked for more than once'),
    ({"roles": ["nope"]}, 'unknown role "nope"'),
    ({"clock": "sundial"}, 'clock must be "virtual" or "wall"'),
])
def test_plan_refuses_bad_requests(kw: dict[str, Any], text: str) -> None:
    with pytest.raises(ConfigError, match=text):
        plan_run(load_config(EMFS), **kw)


@pytest.mark.parametrize("duration", ["-1", "0", "nan", "inf", "1e300"])
def test_cli_refuses_bad_durations(duration: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(EMFS), "--duration", duration, "--no-log", "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rig: error: --duration: expected") and err.count("\n") == 1


# ---------------------------------------------------------------------------------- driving
def records(log: Path) -> list[tuple[str, int, Any]]:
    return [(t, ns, m) for t, ns, m in iter_messages(log) if t != "/rig/stats"]


def test_three_run_until_calls_equal_one_run_bit_for_bit(tmp_path: Path) -> None:
    one, three = tmp_path / "one.mcap", tmp_path / "three.mcap"
    with Rig(emfs("drive_one"), clock=VirtualClock(), log_path=one) as rig:
        whole = rig.run(until_ns=12_000 * MS)
    with Rig(emfs("drive_three"), clock=VirtualClock(), log_path=three) as rig:
        rig.run(until_ns=3_333 * MS)
        rig.run(until_ns=9_000 * MS)
        parts = rig.run(duration_ns=3_000 * MS)
        nodes = {n: dict(m.outputs) for n, m in parts.nodes.items()}
    assert parts.stats.cycles == whole.stats.cycles == 12_000
    assert nodes == {n: dict(m.outputs) for n, m in whole.nodes.items()}
    a, b = records(one), records(three)
    assert len(a) > 10_000 and a == b


def test_step_and_cycles_drive_the_loop(tmp_path: Path) -> None:
    with Rig(emfs("drive_step"), clock=VirtualClock(), log_path=False) as rig:
        view = rig.step(5)
        assert view is rig.view and rig.t_ns == 5 * MS and rig.stats.cycles == 5
        seen = [v.t_ns for v in rig.cycles(until_ns=10 * MS)]
        assert rig.stats.cycles == 10
    # cycles yields after each cycle; the view's time is that of the cycle's hooks (set only with hooks)
    assert len(seen) == 5


def test_a_hook_sees_the_view_and_stops_the_run(tmp_path: Path) -> None:
    log = tmp_path / "hook.mcap"
    seen: list[tuple[int, float, float, float]] = []

    def watch(view: RigView) -> None:
        seen.append((view.t_ns, float(view["EMFS_Fuel.FuelFlow"]), float(view["fms.flow_pph"]),
                     float(view["EMFS_Fuel.$valid"])))
        if view["EMFS_Fuel.FuelFlow"] > 300.0:
            rig.stop("flow above 300 PPH")

    with Rig(emfs("drive_hook"), clock=VirtualClock(), log_path=log) as rig:
        rig.add_hook(watch)
        result = rig.run()
        t_stop = rig.t_ns
        with pytest.raises(TypeError):
            rig.view.message("EMFS_Fuel")["FuelFlow"] = 0.0  # type: ignore[index]
        with pytest.raises(TypeError):
            rig.view.node("fms").outputs["flow_pph"] = 0.0  # type: ignore[index]
    assert result.stats.stopped_by == "flow above 300 PPH"
    assert seen[-1][1] > 300.0 and all(s[1] <= 300.0 for s in seen[:-1])
    assert 8 * 1e9 < t_stop < 9 * 1e9  # PLA ramps 10 -> 90 deg from 8 to 9 s
    # the receiver's value is the quantised one (0.1 PPH) and lags the plant's output
    assert all(round(s[1] * 10) == pytest.approx(s[1] * 10, abs=1e-6) for s in seen)
    assert any(abs(s[1] - s[2]) > 0.05 for s in seen)
    assert seen[0][3] == 0.0 and seen[-1][3] == 1.0  # not yet received at 0, valid later
    stats = [m for _, _, m in iter_messages(log, ["/rig/stats"]) if m.get("final")]
    assert stats and stats[-1]["stopped_by"] == "flow above 300 PPH"
    stops = [m for _, _, m in iter_messages(log, ["/rig/events"]) if m["kind"] == "stop"]
    assert stops and stops[0]["reason"] == "flow above 300 PPH"


def test_a_failing_hook_stops_the_run_with_one_line(tmp_path: Path) -> None:
    def broken(view: RigView) -> None:
        if view.t_ns >= 5 * MS:
            raise ZeroDivisionError("boom")

    with Rig(emfs("drive_broken"), clock=VirtualClock(), log_path=tmp_path / "b.mcap") as rig:
        rig.add_hook(broken)
        with pytest.raises(RunError, match=r"hook .*broken failed at t=0.005000 s: ZeroDivisionError: boom"):
            rig.run()
    info = read_info(tmp_path / "b.mcap")
    assert info.metadata["run_stats"]["stopped_by"] == '"error"'


def test_view_keys_and_unknown_names(tmp_path: Path) -> None:
    with Rig(emfs("drive_view"), clock=VirtualClock(), log_path=False) as rig:
        view = rig.step(100)
        keys = set(view.keys())
        assert {"RIG_Operator.PowerLeverAngle", "RIG_Operator.$valid", "decu.command_v", "decu.pla_deg"} <= keys
        # a message only sent here (no role reads it) is shown as decoded from the sent frame
        assert view["DECU_Status.DECU_Mode"] == rig.nodes["decu"].outputs["mode"]
        assert view["DECU_Status.$valid"] == 1.0
        for bad in ("Nope.X", "EMFS_Fuel.Nope", "fms.nope", "nodot"):
            assert bad not in view
            with pytest.raises(KeyError):
                view[bad]


def test_observer_role_decodes_every_message(tmp_path: Path) -> None:
    # the plant alone, as against a real ECU: it binds only DECU_FuelCmd; observing shows the rest
    with Rig(emfs("drive_obs"), roles=["plant"], clock=VirtualClock(), log_path=False) as plain:
        assert "DECU_Status" not in plain.view.messages
    cfg = emfs("drive_obs")
    with Rig(cfg, roles=["plant"], clock=VirtualClock(), log_path=False, observe=True) as rig, \
            can.Bus(interface="local", channel="drive_obs") as ecu:
        status = rig.plan.messages["DECU_Status"]
        spec = e2e_spec(status)
        assert spec is not None
        values = {s: 0 for s in status.signal_names} | {"DECU_Mode": 2, "FuelFlowDemand": 123.4}
        data = E2ETransmitter(status, spec).encode(values)
        ecu.send(can.Message(arbitration_id=status.frame_id, is_extended_id=False, data=data))
        view = rig.step(2)
        assert view["DECU_Status.DECU_Mode"] == 2 and view["DECU_Status.FuelFlowDemand"] == pytest.approx(123.4)
        rig.step(2000)
        # observed messages time out in the view but are not the run's timeouts (nobody reads them)
        assert view["DECU_Status.$timeout"] == 1.0
        assert rig.stats.timeouts == 1  # DECU_FuelCmd, bound to the FMS: a real timeout


# ---------------------------------------------------------------------------------- sinks
def test_memory_sink_sees_the_frames_of_the_mcap_file(tmp_path: Path) -> None:
    sink = MemorySink()
    log = tmp_path / "sink.mcap"
    with Rig(emfs("drive_sink"), clock=VirtualClock(), log_path=log, sinks=[sink]) as rig:
        rig.run(until_ns=2_000 * MS)
    logged = [(round(f.timestamp * 1e6), f.arbitration_id, bytes(f.data), f.channel, f.is_rx)
              for f in iter_frames(log)]
    mem = [(round(r.log_ns / 1e3), r.frame.arbitration_id, bytes(r.frame.data), r.channel, r.direction == "rx") for r in sink.frames]
    assert len(mem) > 500 and sorted(mem) == sorted(logged)
    assert sink.closed == 1 and sink.summary is not None and sink.summary["stopped_by"] == "duration"
    assert sink.info is not None and sink.info.roles == ("plant", "ecu")
    # every frame carries its DBC message name
    names = {r.message for r in sink.frames}
    assert names == {"EMFS_Actuators", "EMFS_Supply", "EMFS_Fuel", "RIG_Operator", "DECU_ActuatorCmd",
                     "DECU_FuelCmd", "DECU_Status"}


def test_logged_frames_carry_message_names_and_export_filters_them(tmp_path: Path,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "names.mcap"
    with Rig(emfs("drive_names"), clock=VirtualClock(), log_path=log) as rig:
        rig.run(until_ns=1_000 * MS)
    out = tmp_path / "fuel.log"
    assert main(["log", "export", str(log), "--format", "candump", "--message", "DECU_FuelCmd", "-o", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert len(lines) == 100 and all(" 102#" in line for line in lines)


def test_node_ports_units_and_bound_signals_in_the_log(tmp_path: Path) -> None:
    log = tmp_path / "ports.mcap"
    with Rig(emfs("drive_ports"), clock=VirtualClock(), log_path=log) as rig:
        rig.run(until_ns=100 * MS)
    meta = read_metadata(log)
    fms = {k: json.loads(v) for k, v in meta["ports/fms"].items()}
    assert fms["flow_pph"] == {"direction": "output", "unit": "PPH", "signal": "EMFS_Fuel.FuelFlow"}
    assert fms["command_v"] == {"direction": "input", "unit": "V", "signal": "DECU_FuelCmd.FuelMeterCmd"}
    op = {k: json.loads(v) for k, v in meta["ports/operator"].items()}
    assert op["pla_deg"]["unit"] == "deg"  # a profile's ports come from its parameters


def test_rig_close_twice_and_run_after_close(tmp_path: Path) -> None:
    rig = Rig(emfs("drive_close"), clock=VirtualClock(), log_path=tmp_path / "c.mcap")
    rig.run(until_ns=10 * MS)
    rig.close()
    rig.close()
    with pytest.raises(RunError, match="closed"):
        rig.run()


# ---------------------------------------------------------------------------------- Ctrl-C
def test_ctrl_c_exits_130_with_a_complete_log(tmp_path: Path) -> None:
    log = tmp_path / "sigint.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "rig", "run", str(EMFS), "--clock", "wall", "--duration", "60",
         "--bus", "local:drive_sigint", "--log", str(log)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    deadline = time.monotonic() + 60
    assert proc.stdout is not None
    while time.monotonic() < deadline:  # wait until it runs (the plan is printed before cycle 0)
        line = proc.stdout.readline()
        if line.startswith("  role ecu"):
            break
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, (out, err)
    assert "stopped by SIGINT" in out and "rig: interrupted (SIGINT)" in out
    info = read_info(log)
    assert json.loads(info.metadata["run_stats"]["stopped_by"]) == "SIGINT"
    assert 0.5 < json.loads(info.metadata["run_stats"]["sim_time_s"]) < 30


BAD_DBCS = sorted((ROOT / "tests" / "bad_input" / "dbc").glob("*.dbc"))


@pytest.mark.parametrize("dbc", BAD_DBCS, ids=[d.stem for d in BAD_DBCS])
def test_rig_run_applies_the_dbc_rules_before_the_first_cycle(dbc: Path, tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    doc: dict[str, Any] = {"name": "bad_dbc", "dbc": [str(dbc)], "bus": "local:bad_dbc", "duration_s": 1,
                           "nodes": {"op": {"model": "profile", "params": {"outputs": {"x": {"points": [[0, 1]]}}}}}}
    cfg = tmp_path / "bad_dbc.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    assert main(["run", str(cfg), "--no-log", "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rig: error: ") and err.count("\n") == 1 and dbc.name in err


def test_a_node_input_can_be_overridden_and_released(tmp_path: Path) -> None:
    with Rig(emfs("drive_override"), clock=VirtualClock(), log_path=False) as rig:
        rig.run(until_ns=2_000 * MS)
        assert rig.nodes["decu"].outputs["demand_pph"] == pytest.approx(180.0)  # PLA 10 deg: idle
        rig.override_input("decu", "pla_deg", 30.0)
        rig.run(duration_ns=3_000 * MS)
        assert rig.nodes["decu"].inputs["pla_deg"] == 30.0
        assert rig.nodes["decu"].outputs["demand_pph"] == pytest.approx(320.0)  # the schedule at 30 deg
        rig.release_input("decu", "pla_deg")
        rig.run(duration_ns=3_000 * MS)
        assert rig.nodes["decu"].outputs["demand_pph"] == pytest.approx(180.0)
        with pytest.raises(ConfigError, match='Expected signal "PowerLeverAngle" value less than or equal to 120'):
            rig.override_input("decu", "pla_deg", 121.0)
        with pytest.raises(ConfigError, match='node "decu" has no input "nope"'):
            rig.override_input("decu", "nope", 1.0)
