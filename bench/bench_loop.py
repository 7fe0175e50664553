"""Loop lateness at 1 kHz on the wall clock: the empty loop and the EMFS fuel demo, side by side.

Lateness is wake-up time minus deadline for every cycle. Targets (issue 2): with the demo
running, p99 <= 30 us. Reference measured on this machine for an empty loop:
sleep-then-spin p99 27 us (5-16 cycles > 500 us late per 10k), busy-wait p99 3.8 us (0-1 per 10k).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from rig.clock import WaitMode, WallClock  # noqa: E402
from rig.config import load_config  # noqa: E402
from rig.loop import Rig, RunStats, percentiles_us  # noqa: E402


def empty_loop(mode: WaitMode, cycles: int, period_ns: int = 1_000_000) -> RunStats:
    clock = WallClock(mode=mode)
    stats = RunStats(period_ns=period_ns, clock="wall")
    t0 = clock.now_ns()
    for k in range(cycles):
        deadline = t0 + k * period_ns
        woke = clock.sleep_until(deadline)
        late = woke - deadline
        stats.lateness_ns.append(late)
        stats.late_over_500us += late > 500_000
        stats.exec_ns.append(clock.now_ns() - woke)
    stats.cycles = cycles
    return stats


def demo_loop(mode: WaitMode, seconds: float, log: bool) -> RunStats:
    cfg = load_config(ROOT / "configs" / "emfs_fuel.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        log_path: Any = Path(tmp) / "bench.mcap" if log else False
        with Rig(cfg, clock=WallClock(mode=mode), log_path=log_path) as rig:
            return rig.run(int(seconds * 1e9)).stats


def row(name: str, st: RunStats) -> dict[str, Any]:
    lat = percentiles_us(st.lateness_ns)
    ex = percentiles_us(st.exec_ns)
    return {
        "case": name,
        "cycles": st.cycles,
        "late p50 us": lat["p50"],
        "late p99 us": lat["p99"],
        "late p99.9 us": lat["p99.9"],
        "late max us": lat["max"],
        ">500us /10k": 1e4 * st.late_over_500us / max(1, st.cycles),
        "exec p99 us": ex["p99"],
    }


def run(quick: bool = False) -> list[dict[str, Any]]:
    seconds = 3.0 if quick else 10.0
    n = int(seconds * 1000)
    return [
        row("empty, sleep_spin", empty_loop("sleep_spin", n)),
        row("empty, spin", empty_loop("spin", n)),
        row("emfs_fuel demo + MCAP, sleep_spin", demo_loop("sleep_spin", seconds, log=True)),
        row("emfs_fuel demo + MCAP, spin", demo_loop("spin", seconds, log=True)),
    ]


def fmt(v: Any) -> str:
    """Floats with 3 significant digits (0.355, 27.4, 1234), everything else as is."""
    if isinstance(v, float):
        return f"{v:.0f}" if abs(v) >= 1000 else f"{v:.3g}"
    return str(v)


def format_rows(rows: list[dict[str, Any]]) -> str:
    if not rows:
        return ""
    cols = list(rows[0])
    width = {c: max(len(c), *(len(fmt(r[c])) for r in rows)) for c in cols}

    def cell(c: str, v: Any) -> str:
        s = fmt(v)
        return s.ljust(width[c]) if c == cols[0] else s.rjust(width[c])
    lines = ["  ".join(c.ljust(width[c]) if c == cols[0] else c.rjust(width[c]) for c in cols)]
    lines += ["  ".join(cell(c, r[c]) for c in cols) for r in rows]
    return "\n".join(lines)


def main() -> None:
    print(format_rows(run(quick="--quick" in sys.argv)))


if __name__ == "__main__":
    main()
