"""FHEV plant speed: real-time factor of the full coupled plant (switching HSV) at the rig's 1 ms
step, the whole fhev_plant config (plant + CAN + MCAP) in virtual time, and the start-up time to
the first cycle in a fresh process (numba cache warm, and cold). Goal (issue 3): >= 30x real time.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

START_UP = """
import time
t0 = time.perf_counter()
from rig.clock import VirtualClock
from rig.config import load_config
from rig.loop import Rig
with Rig(load_config({cfg!r}), clock=VirtualClock(), log_path=False) as rig:
    rig.run(1_000_000)
print(time.perf_counter() - t0)
"""


def plant_rtf(seconds: float, rounds: int = 3) -> float:
    from plant_models.fhev.powertrain import Powertrain

    best = 0.0
    for _ in range(rounds):
        m = Powertrain()
        m.inputs.update(isg_mode=1, isg_torque_request_nm=60.0, gear=1, hsv_enable=1, hsv_duty_pct=40.0)
        m.step(0.0, 1e-3)  # compile / load outside the timing
        n = int(seconds * 1000)
        t0 = time.perf_counter()
        for k in range(1, n):
            if k == n // 3:
                m.inputs.update(ignition_enable=1, fuel_enable=1, throttle_deg=10.0, hsv_duty_pct=100.0)
            m.step(k * 1e-3, 1e-3)
        best = max(best, (n - 1) * 1e-3 / (time.perf_counter() - t0))
    return best


def scenario_wall_s(config: str, rounds: int = 3) -> float:
    """Best wall time [s] of a config's whole scenario in virtual time, CAN and MCAP included."""
    from rig.clock import VirtualClock
    from rig.config import load_config
    from rig.loop import Rig

    best = float("inf")
    for _ in range(rounds):
        with tempfile.TemporaryDirectory() as tmp, Rig(load_config(ROOT / "configs" / config),
                                                       clock=VirtualClock(), log_path=Path(tmp) / "b.mcap") as rig:
            st = rig.run().stats
        best = min(best, st.wall_time_ns / 1e9)
    return best


def start_up(cold: bool) -> float:
    env = dict(os.environ)
    if cold:
        env["NUMBA_CACHE_DIR"] = tempfile.mkdtemp()
    code = START_UP.format(cfg=str(ROOT / "configs" / "fhev_plant.yaml"))
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def run(quick: bool = False) -> list[dict[str, Any]]:
    seconds = 3.0 if quick else 10.0
    start_up(cold=False)  # make sure the cache is warm
    return [
        {"case": "FHEV plant alone, 1 ms steps, switching HSV [x real time]", "value": plant_rtf(seconds), "goal": ">= 30"},
        {"case": "fhev_plant 10 s: plant + scripted VCU + CAN + MCAP, virtual [s wall]",
         "value": scenario_wall_s("fhev_plant.yaml"), "goal": "-"},
        *([{"case": "fhev_engine_start 10 s: plant + VCU + CAN + MCAP, virtual [s wall]",
            "value": scenario_wall_s("fhev_engine_start.yaml"), "goal": "<= 0.5"}]
          if (ROOT / "configs" / "fhev_engine_start.yaml").exists() else []),
        {"case": "start-up to first cycle, numba cache warm [s]", "value": start_up(cold=False), "goal": "-"},
        {"case": "start-up to first cycle, numba cache cold [s]", "value": start_up(cold=True), "goal": "-"},
    ]


def main() -> None:
    from bench_loop import format_rows

    print(format_rows(run(quick="--quick" in sys.argv)))


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()
