"""EMFS plant speed (issue 5): real-time factor of the full plant (IGV + PTS servos at the paper's
1e-5 s ODE3 step, fuel metering, supply, sensors) at the rig's 1 ms step, and the loop's lateness
at 1 kHz on the wall clock while DECU + plant run (configs/emfs_full.yaml). Goal: >= 30x.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, Path(__file__).resolve().parent):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))


def plant_rtf(seconds: float, rounds: int = 3) -> float:
    from plant_models.emfs.emfs import EMFSPlant

    best = 0.0
    for _ in range(rounds):
        m = EMFSPlant()
        m.inputs.update(igv_voltage_v=6.0, pts_voltage_v=3.0, fuel_command_v=1.5)  # both servos moving
        m.step(0.0, 1e-3)
        n = int(seconds * 1000)
        t0 = time.perf_counter()
        for k in range(1, n):
            m.step(k * 1e-3, 1e-3)
        best = max(best, (n - 1) * 1e-3 / (time.perf_counter() - t0))
    return best


def run(quick: bool = False) -> list[dict[str, Any]]:
    from bench_loop import row

    from rig.clock import WallClock
    from rig.config import load_config
    from rig.loop import Rig

    seconds = 3.0 if quick else 10.0
    rows: list[dict[str, Any]] = [{"case": "EMFS plant alone, 1 ms steps [x real time]", "value": plant_rtf(seconds),
                                   "goal": ">= 30"}]
    with tempfile.TemporaryDirectory() as tmp, Rig(load_config(ROOT / "configs" / "emfs_full.yaml"),
                                                   clock=WallClock(), log_path=Path(tmp) / "b.mcap") as rig:
        st = rig.run(int(seconds * 1e9)).stats
    lat = row("emfs_full DECU + plant + MCAP, 1 kHz wall, sleep_spin", st)
    rows += [{"case": f"{lat['case']}: lateness p50/p99/p99.9 [us]",
              "value": f"{lat['late p50 us']:.1f} / {lat['late p99 us']:.1f} / {lat['late p99.9 us']:.1f}",
              "goal": "p99 <= 30"},
             {"case": "  cycles > 500 us late per 10k; exec p99 [us]",
              "value": f"{lat['>500us /10k']:.1f}; {lat['exec p99 us']:.0f}", "goal": "-"}]
    return rows


def main() -> None:
    from bench_loop import format_rows

    print(format_rows(run(quick="--quick" in sys.argv)))


if __name__ == "__main__":
    main()
