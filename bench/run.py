"""All benchmarks in one run: ``python bench/run.py [--quick] [--replay]``.

Prints one table per concern: codec vs cantools (us and ratio, measured side by side), loop
lateness at 1 kHz (empty loop and the EMFS demo with MCAP logging), MCAP logging CPU per frame, the live stream's cost to the loop.
``--replay`` adds replay timing (bench/bench_replay.py's udp_multicast table: rig replay vs
python-can's player; quick: a 15 s log once, else 1 minute 3 times, ~16 min; its own CLI has
the VM part and the 10-minute figure).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
for p in (HERE, HERE.parent):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

import bench_codec  # noqa: E402
import bench_emfs  # noqa: E402
import bench_fhev  # noqa: E402
import bench_live  # noqa: E402
import bench_log  # noqa: E402
import bench_loop  # noqa: E402
import bench_replay  # noqa: E402
import bench_tractor  # noqa: E402


def main() -> None:
    quick = "--quick" in sys.argv
    benches: list[tuple[str, Callable[..., list[dict[str, Any]]]]] = [
        ("codec vs cantools (strict)", bench_codec.run), ("MCAP logging", bench_log.run),
        ("loop lateness at 1 kHz (wall clock)", bench_loop.run),
        ("FHEV plant speed and start-up", bench_fhev.run),
        ("EMFS plant speed and loop lateness", bench_emfs.run),
        ("tractor plant and closed-loop speed", bench_tractor.run),
        ("live stream: loop lateness without it, unwatched, watched, a stalled client, eight clients",
         bench_live.run),
        ("live stream: sink cost per record on the loop thread", bench_live.run_costs)]
    if "--replay" in sys.argv:
        benches.append(("replay emission error at 2 kHz (udp_multicast, kernel stamps)", bench_replay.run))
    for title, run in benches:
        print(f"\n== {title}")
        print(bench_loop.format_rows(run(quick=quick)), flush=True)


if __name__ == "__main__":
    main()
