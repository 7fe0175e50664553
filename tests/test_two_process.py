"""The EMFS fuel loop as two processes (plant role, ECU role) exchanging CAN frames.

Across processes on this machine the bus is python-can's udp_multicast inside a private network
namespace (never in the host's). Wall clock, so margins are loose; the exact closed-loop figures
are held in virtual time by test_loop.py.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from rig.log.reader import iter_messages, read_info
from rig.netns import DEFAULT_GROUP, run_in_netns

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.netns


def node_values_at(path: Path, node: str, t_s: float) -> dict[str, float]:
    """The node's logged values at ``t_s`` after the start of its log (the two processes do not
    start and stop at the same instant: near the end one of them already misses the other)."""
    start = read_info(path).start_ns
    assert start is not None
    last: dict[str, float] = {}
    for _, log_ns, msg in iter_messages(path, [f"/nodes/{node}"]):
        if log_ns - start > t_s * 1e9:
            break
        last = msg
    return last


def run_two_roles(cfg: Path | str, plant: str, ecu: str, seconds: float, tmp_path: Path,
                  timeout: float) -> tuple[Path, Path]:
    """``rig run cfg`` as two processes, roles ``plant`` and ``ecu``, over udp_multicast in a private
    netns on the wall clock for ``seconds``; both must exit 0. Their logs (plant, ecu)."""
    common = ["--clock", "wall", "--bus", f"udp_multicast:{DEFAULT_GROUP}", "--duration", f"{seconds:g}"]
    logs = tmp_path / f"{plant}.mcap", tmp_path / f"{ecu}.mcap"
    procs = run_in_netns(
        [[sys.executable, "-m", "rig", "run", str(cfg), "--role", role, *common, "--log", str(log)]
         for role, log in zip((plant, ecu), logs, strict=True)],
        timeout=timeout,
        cwd=str(ROOT),
    )
    for p in procs:
        assert p.returncode == 0, p.stderr[-2000:]
    return logs


def copy_config(name: str, tmp_path: Path, **edits: object) -> Path:
    """configs/NAME with its DBC paths made absolute and ``edits`` applied, written to tmp_path."""
    import yaml

    doc = yaml.safe_load((ROOT / "configs" / name).read_text())
    doc["dbc"] = [str((ROOT / "configs" / d).resolve()) for d in doc["dbc"]]
    doc.update(edits)
    cfg = tmp_path / name
    cfg.write_text(yaml.safe_dump(doc))
    return cfg


def test_plant_and_ecu_processes_close_the_loop(tmp_path: Path) -> None:
    plant_log, ecu_log = run_two_roles(ROOT / "configs" / "emfs_fuel.yaml", "plant", "ecu", 6, tmp_path, 90)
    fms = node_values_at(plant_log, "fms", 5.0)
    decu = node_values_at(ecu_log, "decu", 5.0)
    # PLA 10 deg -> 180 PPH ground idle; the processes start a few ms apart, so allow 2 PPH
    assert decu["demand_pph"] == pytest.approx(180.0)
    assert fms["flow_pph"] == pytest.approx(180.0, abs=2.0)
    assert decu["fault"] == 0
    for log in (plant_log, ecu_log):
        counts = {c.topic: c.count for c in read_info(log).channels}
        assert counts["/can/rx"] > 500 and counts["/can/tx"] > 500


def test_emfs_full_as_two_processes(tmp_path: Path) -> None:
    """configs/emfs_full.yaml: the EMFS plant process and the DECU process over udp_multicast.

    Wall clock on a shared machine: the RX timeouts are widened 20x (a process may be descheduled
    for tens of ms), otherwise the DECU's feedback supervision would rightly go to its safe state.
    """
    cfg = copy_config("emfs_full.yaml", tmp_path, rx_timeout_factor=20)
    plant_log, ecu_log = run_two_roles(cfg, "plant", "ecu", 6, tmp_path, 120)
    emfs = node_values_at(plant_log, "emfs", 5.0)
    decu = node_values_at(ecu_log, "decu", 5.0)
    # PLA 10 deg: IGV 10 mm, PTS 35 mm by the DECU's schedule, the same as in virtual time
    assert decu["fault"] == 0
    assert emfs["igv_true_mm"] == pytest.approx(10.0, abs=0.3)
    assert emfs["pts_true_mm"] == pytest.approx(35.0, abs=0.3)


def test_tractor_plant_and_vcu_processes(tmp_path: Path) -> None:
    """configs/tractor.yaml as two processes: the plant role (powertrain, driver, road) and the VCU,
    as with a real VCU on the bench (`--role plant`). The VCU waits for every feedback message,
    starts the tractor (Start -> Accelerate) and settles to the driver's 30 km/h (Cruise); its mode
    transitions are in its own log, the speed in the plant's. RX timeouts widened 20x (a process on
    a shared machine may be descheduled for tens of ms: the VCU would rightly go to SafeState)."""
    # catch_up: the values are compared by time, every cycle computed
    cfg = copy_config("tractor.yaml", tmp_path, rx_timeout_factor=20, overrun="catch_up")
    plant_log, vcu_log = run_two_roles(cfg, "plant", "vcu", 8, tmp_path, 120)
    modes = [m["text"] for _, _, m in iter_messages(vcu_log, ["/rig/events"]) if m["kind"] == "model"]
    assert modes and modes[0].startswith("vcu: Start -> Accelerate"), modes
    assert any("-> Cruise" in t for t in modes) and not any("SafeState" in t for t in modes), modes
    plant = node_values_at(plant_log, "powertrain", 7.0)
    assert plant["ground_speed_kmh"] == pytest.approx(30.0, abs=3.0)
    for log in (plant_log, vcu_log):
        counts = {c.topic: c.count for c in read_info(log).channels}
        assert counts["/can/rx"] > 1000 and counts["/can/tx"] > 1000
