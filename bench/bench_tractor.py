"""Tractor plant speed (issue 14): the real-time factor of the composite powertrain
(plant_models/tractor/powertrain.py) at the rig's 10 ms step, alone on one core, and of the whole
closed loop (configs/tractor.yaml: plant + VCU + driver + road over the CAN codec, virtual time).

The plant alone is driven by the inputs the VCU gave it in a closed-loop run of the config (recorded
once, replayed into a fresh plant for each timing round), so it does what it does in the rig: the
motor drives, the engine runs, the gears shift, the battery charges and discharges. Goal (issue
14): the plant >= 30x real time on one core.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, Path(__file__).resolve().parent):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

CONFIG = ROOT / "configs" / "tractor.yaml"
PLANT = "powertrain"


def recorded_inputs(seconds: float) -> tuple[list[dict[str, float]], Any]:
    """The plant's inputs at each of its steps in a closed-loop run of ``seconds`` (virtual time, no log)
    and the plant's parameters."""
    from rig.clock import VirtualClock
    from rig.config import load_config
    from rig.loop import Rig
    from rig.view import RigView

    trace: list[dict[str, float]] = []
    with Rig(load_config(CONFIG), clock=VirtualClock(), log_path=False) as rig:
        plant = rig.nodes[PLANT]

        def record(view: RigView) -> None:
            trace.append(dict(plant.inputs))

        rig.add_hook(record)
        rig.run(int(seconds * 1e9))
        params = plant.params
    return trace, params


def loop_rtf(seconds: float, rounds: int = 3) -> float:
    """Best real-time factor (wall clock) of the whole closed loop, virtual time, no log, no hook."""
    from rig.clock import VirtualClock
    from rig.config import load_config
    from rig.loop import Rig

    best = 0.0
    for _ in range(rounds):
        with Rig(load_config(CONFIG), clock=VirtualClock(), log_path=False) as rig:
            t0 = time.perf_counter()
            rig.run(int(seconds * 1e9))
            best = max(best, seconds / (time.perf_counter() - t0))
    return best


def plant_rtf(trace: list[dict[str, float]], params: Any, dt: float, rounds: int = 3) -> tuple[float, float]:
    """Best (wall, this thread's CPU) real-time factors of the plant alone stepped through ``trace``."""
    from plant_models.tractor.powertrain import Powertrain

    best_wall = best_cpu = 0.0
    for _ in range(rounds):
        m = Powertrain(params)
        m.step(0.0, dt)  # compile / load outside the timing
        m.reset()
        t0, c0 = time.perf_counter(), time.thread_time()
        for k, inputs in enumerate(trace):
            m.inputs.update(inputs)
            m.step(k * dt, dt)
        wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
        best_wall = max(best_wall, len(trace) * dt / wall)
        best_cpu = max(best_cpu, len(trace) * dt / cpu)
    return best_wall, best_cpu


def run(quick: bool = False) -> list[dict[str, Any]]:
    from rig.config import load_config

    seconds = 20.0 if quick else 60.0
    dt = load_config(CONFIG).period_ns * 1e-9
    trace, params = recorded_inputs(seconds)
    alone, alone_cpu = plant_rtf(trace, params, dt)
    closed = loop_rtf(seconds)
    return [
        {"case": "tractor plant alone, 10 ms steps, closed-loop inputs [x real time]", "value": alone,
         "goal": ">= 30"},
        {"case": "  the same on this thread's CPU time (preemption by others left out) [x]", "value": alone_cpu,
         "goal": "-"},
        {"case": "configs/tractor.yaml closed loop (plant + VCU + CAN codec + E2E), virtual, no log [x]",
         "value": closed, "goal": "-"},
    ]


def main() -> None:
    from bench_loop import format_rows

    print(format_rows(run(quick="--quick" in sys.argv)))


if __name__ == "__main__":
    main()
