"""The DECU against the full EMFS plant over CAN (configs/emfs_full.yaml), in virtual time.

Margins (issue 5): a 20 % stroke position step settles within 1.0 s (2 % band) with at most 5 %
overshoot. Why 1.0 s: the demand is rate-limited (40 mm/s IGV, 30 mm/s PTS: 0.3 s for 20 % of
stroke) and the loop's time constant is ~0.1 s, sampled every 10 ms over CAN with the LVDT's
noise and the DBC's 0.01 mm resolution; 1.0 s leaves margin for the 10 ms transport and the
integrator removing the null offset.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from controllers.decu.actuators import (
    FAULT_E2E,
    FAULT_IGV_FEEDBACK_LOST,
    FAULT_IGV_OUT_OF_RANGE,
    FAULT_PTS_OUT_OF_RANGE,
)
from rig.clock import VirtualClock
from rig.config import parse_config
from rig.log.reader import iter_messages
from rig.loop import Rig

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "emfs_full.yaml"


def run(tmp: Path, name: str, pla: list[list[float]], duration_s: float, faults: list[dict[str, Any]] | None = None) -> Path:
    doc = yaml.safe_load(CONFIG.read_text())
    doc["bus"] = f"local:{name}"
    doc["nodes"]["operator"]["params"]["outputs"]["pla_deg"]["points"] = pla
    if faults:
        doc["faults"] = faults
    log = tmp / f"{name}.mcap"
    with Rig(parse_config(doc, CONFIG, ""), clock=VirtualClock(), log_path=log) as rig:
        result = rig.run(int(duration_s * 1e9))
    assert result.stats.decode_errors == 0
    return log


def series(log: Path, node: str, port: str) -> list[tuple[float, float]]:
    out, t0 = [], None
    for _, t_ns, m in iter_messages(log, [f"/nodes/{node}"]):
        t0 = t_ns if t0 is None else t0
        out.append(((t_ns - t0) / 1e9, float(m[port])))
    return out


def step_metrics(pos: list[tuple[float, float]], t_step: float, target: float) -> tuple[float, float, float]:
    start = [v for t, v in pos if t <= t_step][-1]
    step = target - start
    after = [(t, v) for t, v in pos if t > t_step]
    peak = max((v - start) / step for _, v in after)
    band = 0.02 * abs(step)
    settle = next(t for i, (t, _) in enumerate(after) if all(abs(v - target) <= band for _, v in after[i:]))
    return step, 100.0 * (peak - 1.0), settle - t_step


@pytest.mark.parametrize(("actuator", "pla_to", "target", "stroke"), [
    ("igv", 34.0, 22.0, 60.0),   # IGV schedule 10 -> 22 mm: 12 mm = 20 % of its 60 mm stroke
    ("pts", 40.0, 26.0, 45.0),   # PTS schedule 35 -> 26 mm: 9 mm = 20 % of its 45 mm stroke
])
def test_position_step_of_20_percent_stroke(tmp_path: Path, actuator: str, pla_to: float, target: float, stroke: float) -> None:
    log = run(tmp_path, f"step_{actuator}", [[0, 10], [5, 10], [5.01, pla_to]], 8.0)
    step, overshoot, settle = step_metrics(series(log, "emfs", f"{actuator}_true_mm"), 5.0, target)
    print(f"{actuator}: step {step:.2f} mm ({100 * abs(step) / stroke:.0f} % stroke), overshoot {overshoot:.2f} % "
          f"(limit 5 %), 2 % settling {settle:.2f} s (limit 1.0 s)")
    assert abs(abs(step) / stroke - 0.20) < 0.01
    assert overshoot <= 5.0
    assert settle <= 1.0


def last(log: Path, node: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for _, _, m in iter_messages(log, [f"/nodes/{node}"]):
        out = m
    return out


@pytest.mark.parametrize(("fault", "code"), [
    ({"message": "EMFS_Actuators", "action": "drop", "from_s": 6.0}, FAULT_IGV_FEEDBACK_LOST),
    ({"message": "EMFS_Actuators", "action": "corrupt_crc", "from_s": 6.0}, FAULT_E2E),
    ({"message": "EMFS_Actuators", "action": "set", "signal": "IGV_Position", "value": 80.0, "from_s": 6.0},
     FAULT_IGV_OUT_OF_RANGE),
    ({"message": "EMFS_Actuators", "action": "set", "signal": "PTS_Position", "value": 70.0, "from_s": 6.0},
     FAULT_PTS_OUT_OF_RANGE),
])
def test_safe_state_paths(tmp_path: Path, fault: dict[str, Any], code: int) -> None:
    """Loss, E2E failure or an implausible position: actuators to the retracted end stop, fuel to
    its minimum (the idle flow of the schedule, 180 PPH), the fault code reported, latched."""
    log = run(tmp_path, f"safe_{code}", [[0, 60]], 10.0, [fault])
    decu = last(log, "decu")
    emfs = last(log, "emfs")
    assert decu["fault"] == code and decu["mode"] == 2  # SafeState
    assert decu["demand_pph"] == pytest.approx(180.0)
    assert emfs["igv_true_mm"] < 0.5 and emfs["pts_true_mm"] < 0.5  # retracted, 4 s after the fault
    events = [m for _, _, m in iter_messages(log, ["/rig/events"]) if m["kind"] == "fault"]
    assert events and fault["action"] in events[0]["text"]
    # before the fault the loop was running normally at the PLA 60 deg schedule
    igv = series(log, "emfs", "igv_true_mm")
    assert [v for t, v in igv if t <= 5.9][-1] == pytest.approx(35.0, abs=0.3)
