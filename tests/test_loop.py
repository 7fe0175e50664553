"""The spine's loop in virtual time: the EMFS fuel loop closed over the virtual CAN bus."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path
from typing import Any, ClassVar

import can
import pytest
import yaml
from mcap.reader import make_reader

from rig.clock import VirtualClock
from rig.config import load_config, parse_config
from rig.errors import ConfigError, RunError
from rig.log.reader import iter_messages, read_attachments, read_info
from rig.loop import Rig
from rig.model import Model, Port

ROOT = Path(__file__).resolve().parents[1]
EMFS = ROOT / "configs" / "emfs_fuel.yaml"


def emfs_doc() -> dict[str, Any]:
    doc: dict[str, Any] = yaml.safe_load(EMFS.read_text())
    return doc


def config_from(doc: dict[str, Any], tmp_path: Path, channel: str) -> Any:
    doc = dict(doc)
    doc["bus"] = f"local:{channel}"
    path = ROOT / "configs" / "emfs_fuel.yaml"  # keep relative DBC paths resolving
    return parse_config(doc, path, yaml.safe_dump(doc))


def run(cfg: Any, tmp_path: Path, name: str = "run.mcap", duration_s: float | None = None, **kw: Any) -> Any:
    with Rig(cfg, clock=VirtualClock(), log_path=tmp_path / name, **kw) as rig:
        return rig.run(None if duration_s is None else int(duration_s * 1e9))


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path]:
    tmp = tmp_path_factory.mktemp("demo")
    cfg = config_from(emfs_doc(), tmp, "demo_a")
    return run(cfg, tmp), tmp


def test_fuel_loop_tracks_pla_schedule(demo: tuple[Any, Path]) -> None:
    result, _ = demo
    fms, decu = result.nodes["fms"], result.nodes["decu"]
    # PLA 30 deg at the end: 320 PPH by the schedule; the DECU sees FuelFlow at 0.1 PPH resolution
    assert decu.outputs["demand_pph"] == pytest.approx(320.0)
    assert fms.outputs["flow_pph"] == pytest.approx(320.0, abs=1.0)
    assert decu.outputs["fault"] == 0
    st = result.stats
    assert st.decode_errors == 0 and st.timeouts == 0
    assert sum(v for k, v in st.e2e.items() if k not in ("OK", "INITIAL")) == 0


def test_log_matches_run_statistics(demo: tuple[Any, Path]) -> None:
    result, _ = demo
    info = read_info(result.log_path)
    counts = {c.topic: c.count for c in info.channels}
    assert counts["/can/tx"] == result.stats.frames_out
    # frames between the two roles of this process are logged once, on /can/tx
    assert counts.get("/can/rx", 0) == result.stats.frames_in - result.stats.frames_in_local
    assert result.stats.frames_in_local == result.stats.frames_in > 0
    # plain mcap reader agrees
    with open(result.log_path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    by_topic = {ch.topic: summary.statistics.channel_message_counts.get(cid, 0) for cid, ch in summary.channels.items()}
    assert by_topic["/can/tx"] == result.stats.frames_out
    att = read_attachments(result.log_path)
    assert "dbc/agt1500_emfs.dbc" in att and "config/emfs_fuel.yaml" in att
    assert att["dbc/agt1500_emfs.dbc"] == (ROOT / "dbc" / "agt1500_emfs.dbc").read_bytes()
    assert "run" in info.metadata and info.metadata["run"]["clock"] == "virtual"
    # 30 s at 10 ms: 3000 DECU_FuelCmd frames, sent by the ecu role, received by the plant role
    assert sum(1 for t, _, m in iter_messages(result.log_path, ["/signals/DECU_FuelCmd"])) == 3000
    assert info.start_ns is not None and info.end_ns is not None
    assert (info.end_ns - info.start_ns) == pytest.approx(30e9, abs=20e6)


def signal_channels(path: Path) -> list[tuple[str, int, dict[str, Any]]]:
    return [m for m in iter_messages(path) if m[0].startswith("/signals/")]


def test_virtual_time_is_deterministic(demo: tuple[Any, Path], tmp_path: Path) -> None:
    result, _ = demo
    again = run(config_from(emfs_doc(), tmp_path, "demo_b"), tmp_path, "again.mcap")
    a, b = signal_channels(result.log_path), signal_channels(again.log_path)
    assert len(a) > 10_000
    assert a == b


def test_plant_alone_times_out_on_missing_ecu(tmp_path: Path) -> None:
    cfg = config_from(emfs_doc(), tmp_path, "alone")
    result = run(cfg, tmp_path, roles=["plant"], duration_s=1.0)
    assert result.stats.timeouts >= 1
    events = [m for t, _, m in [(x[0], x[1], x[2]) for x in iter_messages(result.log_path, ["/rig/events"])]]
    assert any(e["kind"] == "timeout" and "DECU_FuelCmd" in e["text"] for e in events)


def test_ecu_alone_reports_lost_flow_feedback(tmp_path: Path) -> None:
    doc = emfs_doc()
    # the operator asks the DECU to run, on a bench without a plant
    doc["roles"]["plant"]["nodes"] = ["fms"]
    doc["roles"]["bench"] = {"nodes": ["operator"]}
    cfg = config_from(doc, tmp_path, "ecu_alone")
    result = run(cfg, tmp_path, roles=["ecu", "bench"], duration_s=2.0)
    assert result.nodes["decu"].outputs["fault"] == 5  # FuelFlowFeedbackLost


class Corrupter(Model):
    """Test-only node: at t >= 2 s, sends EMFS_Fuel frames with a bad CRC on its own bus handle."""

    OUTPUTS: ClassVar[dict[str, Port]] = {}
    channel = "corrupt"

    def reset(self) -> None:
        self.bus = can.Bus(interface="local", channel=self.channel)

    def close(self) -> None:
        self.bus.shutdown()

    def step(self, t: float, dt: float) -> None:
        if 2.0 <= t < 2.5 and round(t * 1000) % 10 == 5:
            self.bus.send(can.Message(arbitration_id=0x202, is_extended_id=False, data=bytes(8)))


def test_e2e_crc_errors_are_counted_and_logged(tmp_path: Path) -> None:
    doc = emfs_doc()
    doc["nodes"]["bad"] = {"model": "test_loop:Corrupter"}
    doc["roles"]["attacker"] = {"nodes": ["bad"]}
    Corrupter.channel = "e2e_case"
    cfg = config_from(doc, tmp_path, "e2e_case")
    result = run(cfg, tmp_path, duration_s=4.0)
    assert result.stats.e2e["CRC_ERROR"] == 50
    # each arrives 5 ms after a genuine frame, before the next is due: extra traffic on the id,
    # counted and logged, and the message stays valid (the DECU never loses its flow feedback)
    assert result.stats.frames_extra == 50
    events = [m for _, _, m in iter_messages(result.log_path, ["/rig/events"])]
    extra = [e for e in events if e["kind"] == "extra_frame"]
    assert len(extra) == 10 + 0 and all("CRC_ERROR" in e["text"] and "EMFS_Fuel" in e["text"] for e in extra)
    assert not [e for e in events if e["kind"] == "invalid"]
    assert result.nodes["decu"].outputs["fault"] == 0


def test_out_of_range_output_is_one_line_error(tmp_path: Path) -> None:
    doc = emfs_doc()
    doc["nodes"]["operator"]["params"]["outputs"]["pla_deg"]["points"] = [[0, 10], [1, 150]]
    cfg = config_from(doc, tmp_path, "oor")
    with pytest.raises(RunError) as err:
        run(cfg, tmp_path, duration_s=2.0)
    text = str(err.value)
    assert "\n" not in text
    assert 'Expected signal "PowerLeverAngle" value less than or equal to 120' in text
    assert 'node "operator"' in text
    # the log written up to the failure stays readable
    assert read_info(tmp_path / "run.mcap").message_count > 0


def test_out_of_range_clamp_mode(tmp_path: Path) -> None:
    doc = emfs_doc()
    doc["out_of_range"] = "clamp"
    doc["nodes"]["operator"]["params"]["outputs"]["pla_deg"]["points"] = [[0, 10], [1, 150]]
    result = run(config_from(doc, tmp_path, "clamp"), tmp_path, duration_s=8.0)
    assert result.nodes["decu"].outputs["demand_pph"] == pytest.approx(1000.0)  # PLA 120 deg


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda d: d["nodes"]["fms"]["inputs"].update(command_v="DECU_FuelCmd.NoSuchSignal"),
         'unknown signal "NoSuchSignal" in message "DECU_FuelCmd"'),
        (lambda d: d["nodes"]["fms"]["inputs"].update(command_v="NoSuchMessage.X"), 'unknown message "NoSuchMessage"'),
        (lambda d: d["nodes"]["fms"]["inputs"].update(no_port="DECU_FuelCmd.FuelMeterCmd"), 'has no input "no_port"'),
        (lambda d: d["nodes"]["fms"].update(model="nope.nothing"), 'unknown model "nope.nothing"'),
        (lambda d: d["nodes"]["decu"].update(period_us=1500), "integer multiple of the base period"),
        (lambda d: d.update(colour="blue"), "unknown key(s) colour"),
    ],
)
def test_config_errors_are_one_line(tmp_path: Path, edit: Any, needle: str) -> None:
    doc = emfs_doc()
    edit(doc)
    with pytest.raises(ConfigError) as err:
        cfg = config_from(doc, tmp_path, "cfgerr")
        Rig(cfg, clock=VirtualClock(), log_path=False).close()
    assert needle in str(err.value)
    assert "\n" not in str(err.value)
    assert "emfs_fuel.yaml" in str(err.value)


def test_yaml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nnodes: [unclosed\n")
    with pytest.raises(ConfigError) as err:
        load_config(bad)
    assert str(bad) in str(err.value) and "line" in str(err.value) and "\n" not in str(err.value)


class ThreadBomb(Model):
    """Test-only node: starts a thread that raises at t = 0.5 s."""

    def step(self, t: float, dt: float) -> None:
        if abs(t - 0.5) < dt / 2:
            th = threading.Thread(target=self._boom, name="bomb")
            th.start()
            th.join()

    @staticmethod
    def _boom() -> None:
        raise ValueError("pressure sensor thread died")


def test_thread_failure_stops_the_run(tmp_path: Path) -> None:
    doc = emfs_doc()
    doc["nodes"]["bomb"] = {"model": "test_loop:ThreadBomb"}
    doc["roles"]["plant"]["nodes"].append("bomb")
    with pytest.raises(RunError, match="thread bomb failed: ValueError: pressure sensor thread died"):
        run(config_from(doc, tmp_path, "bomb"), tmp_path, duration_s=2.0)
    assert read_info(tmp_path / "run.mcap").complete


class CtrlC(Model):
    """Test-only node: the operator presses Ctrl-C at t = 1 s."""

    def step(self, t: float, dt: float) -> None:
        if abs(t - 1.0) < dt / 2:
            os.kill(os.getpid(), signal.SIGINT)


def test_ctrl_c_stops_cleanly_with_a_valid_log(tmp_path: Path) -> None:
    doc = emfs_doc()
    doc["nodes"]["ctrlc"] = {"model": "test_loop:CtrlC"}
    doc["roles"]["plant"]["nodes"].append("ctrlc")
    result = run(config_from(doc, tmp_path, "ctrlc"), tmp_path, duration_s=5.0)
    assert result.stats.stopped_by == "SIGINT"
    assert result.stats.cycles == pytest.approx(1001, abs=2)
    info = read_info(tmp_path / "run.mcap")
    assert info.complete
    assert {c.topic: c.count for c in info.channels}["/can/tx"] == result.stats.frames_out


def test_close_twice_is_safe(tmp_path: Path) -> None:
    rig = Rig(config_from(emfs_doc(), tmp_path, "close2"), clock=VirtualClock(), log_path=tmp_path / "c.mcap")
    rig.close()
    rig.close()
    with pytest.raises(RunError):
        rig.run(1000)


def test_override_errors_and_sources_name_the_config_key(tmp_path: Path) -> None:
    where = f"{EMFS}: nodes.fms.params"
    doc = emfs_doc()
    doc["nodes"]["fms"]["params"] = {"backup_flow_pph": 120}
    with Rig(config_from(doc, tmp_path, "override_ok"), clock=VirtualClock(), log_path=False) as rig:
        meta = rig.nodes["fms"].params.meta("backup_flow_pph")
        assert meta.value == 120 and meta.source == f"override in {where}"
    for value, needle in ((-5, 'expected parameter "backup_flow_pph" greater than or equal to 0'),
                          ("120", 'parameter "backup_flow_pph" must be a finite number like')):
        doc["nodes"]["fms"]["params"] = {"backup_flow_pph": value}
        with pytest.raises(ConfigError) as err:
            Rig(config_from(doc, tmp_path, "override_bad"), clock=VirtualClock(), log_path=False).close()
        assert str(err.value).startswith(f"{where}.backup_flow_pph: ") and needle in str(err.value)
    doc["nodes"]["fms"]["params"] = {"bakup_flow_pph": 120}
    with pytest.raises(ConfigError) as err:
        Rig(config_from(doc, tmp_path, "override_typo"), clock=VirtualClock(), log_path=False).close()
    assert str(err.value).startswith(f'{where}: unknown parameter "bakup_flow_pph" (parameters of ')


def test_composite_model_overrides_name_the_config_key(tmp_path: Path) -> None:
    doc: dict[str, Any] = yaml.safe_load((ROOT / "configs" / "emfs_full.yaml").read_text())
    doc["bus"] = "local:composite_override"
    doc["nodes"]["emfs"]["params"] = {"fuel.backup_flow_pph": -1}
    cfg = parse_config(doc, ROOT / "configs" / "emfs_full.yaml")
    with pytest.raises(ConfigError) as err:
        Rig(cfg, clock=VirtualClock(), log_path=False).close()
    assert str(err.value).startswith(f"{cfg.path}: nodes.emfs.params.fuel.backup_flow_pph: ")
    doc["nodes"]["emfs"]["params"] = {"fule.backup_flow_pph": 1}
    with pytest.raises(ConfigError) as err:
        Rig(parse_config(doc, ROOT / "configs" / "emfs_full.yaml"), clock=VirtualClock(), log_path=False).close()
    assert str(err.value).startswith(f'{cfg.path}: nodes.emfs.params: parameter "fule.backup_flow_pph" names no component')


def test_sinks_idle_gets_the_time_left_before_each_cycle(monkeypatch: pytest.MonkeyPatch) -> None:
    """``Sink.idle``: on the wall clock, before each cycle, the time left to its deadline less
    IDLE_MARGIN_NS (never more than a period); in virtual time None; a sink that does not override it
    is never called for it."""
    import time

    from rig.clock import WallClock
    from rig.loop import IDLE_MARGIN_NS
    from rig.sinks import Sink

    class Idle(Sink):
        def __init__(self) -> None:
            self.budgets: list[int | None] = []
            self.spent_ns = 0

        def idle(self, budget_ns: int | None) -> None:
            self.budgets.append(budget_ns)
            if budget_ns is not None:  # uses half of it, as deferred work would
                t0 = time.perf_counter_ns()
                while time.perf_counter_ns() - t0 < budget_ns // 2:
                    pass
                self.spent_ns += time.perf_counter_ns() - t0

    class Plain(Sink):
        """Overrides no hook: the base's ``idle`` (counted here) must never be called."""

    base_calls: list[int | None] = []
    monkeypatch.setattr(Sink, "idle", lambda self, budget_ns: base_calls.append(budget_ns))
    config = load_config(Path(__file__).parents[1] / "configs/emfs_fuel.yaml")
    virtual, plain = Idle(), Plain()
    with Rig(config, clock=VirtualClock(), log_path=False, sinks=[virtual, plain]) as rig:
        rig.run(100_000_000)
    assert virtual.budgets == [None] * 100
    assert base_calls == []  # a sink without idle work costs the loop nothing, not even a call
    wall = Idle()
    with Rig(config, clock=WallClock(), log_path=False, sinks=[wall]) as rig:
        result = rig.run(200_000_000)
    period = config.period_ns
    assert 0 < len(wall.budgets) <= 200  # the cycles whose slack was more than the margin
    assert all(b is not None and 0 < b <= period - IDLE_MARGIN_NS + 1 for b in wall.budgets)
    assert result.stats.cycles == 200 and wall.spent_ns > 0
    # the loop's own bookkeeping untouched: every frame received and used, as without the sink
    assert result.stats.frames_bad == 0 and result.stats.frames_in > 0 and result.stats.timeouts == 0
