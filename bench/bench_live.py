"""The live stream's cost to the loop, side by side: without it, unwatched, watched, and with a stalled client.

    python bench/bench_live.py [--seconds S] [--repeat R] [--rows A,B] [--json OUT]

Two tables from one run:

1. **Loop lateness** (the issue's goal: percentiles unchanged within noise at 1 kHz with the
   emfs_full rig). configs/emfs_full.yaml, both roles on its ``local:`` bus, the wall clock, 1 kHz,
   the MCAP log written (as ``rig run`` does), with the realtime settings (SCHED_FIFO 50, locked
   memory; the log's writer thread at 49; ``--normal``: normal scheduling), for S seconds; each row in its own fresh process, once
   per repeat, in an order rotated per repeat; the row with the median p99 is shown with the runs'
   p99s beside it. Rows: ``no live stream``; ``live: no client`` (the server up, nobody subscribed);
   ``live: 1 client`` (a client process subscribed to every channel, reading); ``live: 1 client +
   1 stalled`` (one more that subscribes everything and reads nothing until the run is over, with a
   4 KiB socket buffer, so its outbox overflows); ``live: 8 clients`` (eight reading clients: the
   SDK's threads send every message eight times, beside the loop on the same CPUs). The clients are the protocol client of the tests
   (tests/foxglove_client.py), each its own process, connected and subscribed before the run starts.
   Per client: the messages the rig offered it (logged while it was subscribed), those it received,
   and the difference: what it lost (the SDK drops a slow client's oldest messages; it reports only
   that an outbox was full, counted as ``outbox full``).
2. **Sink cost per message on the loop thread** (goal <= 2 us): the records of 2 s of emfs_full
   (virtual time, kept by a MemorySink: frames, signals, node samples) given again to ``LiveSink``
   unwatched / watched by a reading client / watched by a reading and a stalled client, and to
   ``McapSink`` (the log, for reference), at 1 kHz as the loop gives them: a cycle's records back to
   back (``in the cycle``: the loop thread's CPU time per record, ``time.thread_time_ns``, and the
   p99 of a cycle's time in the sink), then the sink's idle work before the next cycle (``idle
   time``: the live stream's encoding and ``Channel.log``, which the loop does in its spare time).
   ``back to back``: every record of a kind at once, no idle time between them (the live sink's
   records then wait for close). Medians of ``--repeat`` passes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

CONFIG = ROOT / "configs" / "emfs_full.yaml"
CLIENT = ROOT / "tests" / "foxglove_client.py"
ROWS = ("no live stream", "live: no client", "live: 1 client", "live: 1 client + 1 stalled", "live: 8 clients")
#: the client processes of a lateness row, by their mode (tests/foxglove_client.py --mode)
ROW_CLIENTS = {"live: 1 client": ["read"], "live: 1 client + 1 stalled": ["read", "stall"], "live: 8 clients": ["read"] * 8}
COST_ROWS = ("McapSink (log)", "LiveSink, no client", "LiveSink, 1 client", "LiveSink, 1 client + 1 stalled")
STALLED_RCVBUF = 4096


# -- clients ----------------------------------------------------------------------------------------
class Clients:
    """Client processes (tests/foxglove_client.py): started on a URL, connected and subscribed when
    :meth:`wait_ready` returns; :meth:`finish` lets the stalled ones read and collects every count."""

    def __init__(self, url: str, modes: Sequence[str], tmp: Path) -> None:
        self.outs = [tmp / f"client{i}-{mode}.json" for i, mode in enumerate(modes)]
        self.modes = list(modes)
        self.procs = [
            subprocess.Popen([sys.executable, str(CLIENT), url, "--mode", mode, "--out", str(out),
                              *(["--rcvbuf", str(STALLED_RCVBUF)] if mode == "stall" else [])],
                             cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
            for mode, out in zip(modes, self.outs, strict=True)
        ]

    def wait_ready(self, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not all(Path(f"{o}.ready").exists() for o in self.outs):
            if time.monotonic() > deadline or any(p.poll() is not None for p in self.procs):
                raise RuntimeError("bench_live: a client did not connect")
            time.sleep(0.05)
        time.sleep(0.3)  # the subscriptions reach the server

    def finish(self) -> list[dict[str, Any]]:
        for p in self.procs:  # the stalled clients read what reached them, then end
            if p.stdin is not None:
                p.stdin.close()
        results = []
        for mode, p, o in zip(self.modes, self.procs, self.outs, strict=True):
            try:
                p.wait(timeout=120)
            except subprocess.TimeoutExpired:
                p.kill()
            r = json.loads(o.read_text()) if o.exists() else {"received": -1}
            r["mode"] = mode
            results.append(r)
        return results


# -- table 1: one lateness row, in its own process ----------------------------------------------------
def run_lateness(row: str, seconds: float, realtime: bool = True, config: Path = CONFIG) -> dict[str, Any]:
    from rig.clock import VirtualClock, WallClock
    from rig.config import load_config
    from rig.live import LiveAddress, LiveSink
    from rig.loop import Rig
    from rig.realtime import REALTIME_OFF, RealtimeSettings

    with Rig(load_config(config), clock=VirtualClock(), log_path=False, realtime=REALTIME_OFF) as warm:
        warm.run(200_000_000)  # numba's cached plant code loaded before the wall-clock run
    modes = ROW_CLIENTS.get(row, [])
    with tempfile.TemporaryDirectory(prefix="bench-live-") as tmp:
        live = LiveSink(LiveAddress("127.0.0.1", 0)) if row != "no live stream" else None
        with Rig(load_config(config), clock=WallClock(), log_path=Path(tmp) / "b.mcap",
                 sinks=[live] if live is not None else [],
                 realtime=RealtimeSettings() if realtime else REALTIME_OFF) as rig:
            fifo = rig.realtime.fifo_priority is not None
            clients = Clients(live.url, modes, Path(tmp)) if live is not None and modes else None
            if clients is not None:
                clients.wait_ready()
            stats = rig.run(round(seconds * 1e9)).stats
        report = live.report() if live is not None else None
        received = clients.finish() if clients is not None else []
    s = stats.summary()
    lat = s["lateness_us"]
    offered = [c.offered for c in report.clients] if report is not None else []
    return {"fifo": fifo, "cycles": s["cycles"], "p50": lat["p50"], "p99": lat["p99"], "p99.9": lat["p99.9"], "max": lat["max"],
            "late_per_10k": s["late_over_500us_per_10k"], "skipped": s.get("cycles_skipped", 0),
            "exec_p99": s["exec_us"]["p99"], "stopped_by": s["stopped_by"],
            "sent": report.messages if report is not None else 0,
            "dropped": report.dropped if report is not None else 0,
            "outbox_full": report.outbox_full if report is not None else 0,
            "offered": offered, "received": [r["received"] for r in received], "modes": modes}


# -- table 2: sink cost per record -------------------------------------------------------------------
def record_run() -> Any:
    """2 s of emfs_full in virtual time, every record kept."""
    from rig.clock import VirtualClock
    from rig.config import load_config
    from rig.loop import Rig
    from rig.realtime import REALTIME_OFF
    from rig.sinks import MemorySink

    mem = MemorySink()
    with Rig(load_config(CONFIG), clock=VirtualClock(), log_path=False, sinks=[mem], realtime=REALTIME_OFF) as rig:
        rig.run(2_000_000_000)
    return mem


def time_sink(sink: Any, mem: Any) -> dict[str, float]:
    """ns per record of each kind given back to back (one timed loop per kind)."""
    per: dict[str, float] = {}
    frame, signals, node = sink.frame, sink.signals, sink.node
    perf = time.perf_counter_ns
    t = perf()
    for f in mem.frames:
        frame(f.log_ns, f.direction, f.frame, f.channel, f.message)
    per["frame"] = (perf() - t) / len(mem.frames)
    t = perf()
    for r in mem.signal_records:
        signals(r.log_ns, r.name, r.values)
    per["signals"] = (perf() - t) / len(mem.signal_records)
    t = perf()
    for r in mem.node_records:
        node(r.log_ns, r.name, r.values)
    per["node"] = (perf() - t) / len(mem.node_records)
    return per


def cycles_of(mem: Any) -> list[list[tuple[str, tuple[Any, ...]]]]:
    """The records grouped into the loop cycles they came from (by log time), in their kinds' order."""
    by_t: dict[int, list[tuple[str, tuple[Any, ...]]]] = {}
    for f in mem.frames:
        by_t.setdefault(f.log_ns, []).append(("frame", (f.log_ns, f.direction, f.frame, f.channel, f.message)))
    for r in mem.signal_records:
        by_t.setdefault(r.log_ns, []).append(("signals", (r.log_ns, r.name, r.values)))
    for r in mem.node_records:
        by_t.setdefault(r.log_ns, []).append(("node", (r.log_ns, r.name, r.values)))
    return [by_t[t] for t in sorted(by_t)]


def time_paced(sink: Any, cycles: list[list[tuple[str, tuple[Any, ...]]]]) -> dict[str, float]:
    """The records at 1 kHz as the loop gives them: a cycle's records back to back, then the sink's
    idle work (``Sink.idle``, within the time left to the next cycle less the loop's margin). The
    loop thread's CPU time per record in the cycle and in the idle work, and the p99 of a cycle's
    wall time in the sink (in-cycle part) [us]."""
    from rig.loop import IDLE_MARGIN_NS

    calls = {"frame": sink.frame, "signals": sink.signals, "node": sink.node}
    idle = sink.idle
    perf, cpu = time.perf_counter_ns, time.thread_time_ns
    cycle_cpu = idle_cpu = n = 0
    per_cycle: list[int] = []
    deadline = perf()
    for records in cycles:
        now = perf()
        if deadline - now - IDLE_MARGIN_NS > 0:
            c0 = cpu()
            idle(deadline - now - IDLE_MARGIN_NS)
            idle_cpu += cpu() - c0
        while perf() < deadline - 300_000:
            time.sleep(0.0002)
        while perf() < deadline:
            pass
        w0, c0 = perf(), cpu()
        for kind, args in records:
            calls[kind](*args)
        per_cycle.append(perf() - w0)
        cycle_cpu += cpu() - c0
        n += len(records)
        deadline += 1_000_000
    per_cycle.sort()
    return {"cycle_cpu": cycle_cpu / n, "idle_cpu": idle_cpu / n,
            "cycle_p99_us": per_cycle[int(len(per_cycle) * 0.99)] / 1000}


def run_cost(repeat: int) -> dict[str, dict[str, Any]]:
    from rig.live import LiveAddress, LiveSink
    from rig.sinks import McapSink

    mem = record_run()
    assert mem.info is not None
    cycles = cycles_of(mem)
    out: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory(prefix="bench-live-cost-") as tmp:
        for row in COST_ROWS:
            passes: list[dict[str, float]] = []
            extra: dict[str, Any] = {}
            for i in range(repeat):
                if row.startswith("McapSink"):
                    sink: Any = McapSink(Path(tmp) / f"c{i}.mcap")
                    sink.start(mem.info)
                    passes.append(time_sink(sink, mem) | time_paced(sink, cycles))
                    sink.close()
                    continue
                sink = LiveSink(LiveAddress("127.0.0.1", 0))
                sink.start(mem.info)
                modes = {"LiveSink, 1 client": ["read"], "LiveSink, 1 client + 1 stalled": ["read", "stall"]}.get(row, [])
                clients = Clients(sink.url, modes, Path(tmp) / f"{len(out)}-{i}") if modes else None
                if clients is not None:
                    (Path(tmp) / f"{len(out)}-{i}").mkdir(exist_ok=True)
                    clients.wait_ready()
                passes.append(time_sink(sink, mem) | time_paced(sink, cycles))
                sink.close()  # the records still waiting go out
                report = sink.report()
                if clients is not None:
                    got = clients.finish()
                    extra = {"sent": report.messages if report else 0, "received": [g["received"] for g in got]}
            out[row] = {k: statistics.median(p[k] for p in passes) for k in passes[0]} | extra
    out["_records"] = {"frame": len(mem.frames), "signals": len(mem.signal_records), "node": len(mem.node_records)}
    return out


# -- orchestration -----------------------------------------------------------------------------------
def run_rows(rows: Sequence[str], seconds: float, repeat: int, realtime: bool = True,
             config: Path = CONFIG) -> dict[str, list[dict[str, Any]]]:
    runs: dict[str, list[dict[str, Any]]] = {r: [] for r in rows}
    for rep in range(repeat):
        order = list(rows[rep % len(rows):]) + list(rows[:rep % len(rows)])
        for row in order:
            argv = [sys.executable, str(Path(__file__).resolve()), "--child", row, "--seconds", repr(seconds),
                    "--config", str(config), *([] if realtime else ["--normal"])]
            p = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=seconds * 4 + 180, check=False)
            if p.returncode != 0:
                tail = (p.stderr.strip().splitlines() or ["(no output)"])[-1]
                print(f"bench_live: {row} run {rep + 1} failed (exit {p.returncode}): {tail}", file=sys.stderr)
                runs[row].append({"failed": True, "error": tail})
                continue
            result = json.loads(p.stdout.strip().splitlines()[-1])
            runs[row].append(result)
            print(f"bench_live: {row} run {rep + 1}/{repeat}: p99 {result['p99']:.1f} us", file=sys.stderr, flush=True)
    return runs


def _num(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"


def _clients_cell(mode: str, counts: list[tuple[int, int]]) -> str:
    """``read: offered 6217, received 6217, lost 0``; for several clients of a mode, the range."""
    if len(counts) == 1:
        o, r = counts[0]
        return f"{mode}: offered {o}, received {r}, lost {o - r}"
    lost = [o - r for o, r in counts]
    return (f"{len(counts)} x {mode}: offered {min(o for o, _ in counts)}-{max(o for o, _ in counts)}, "
            f"lost {min(lost)}-{max(lost)}")


def lateness_table(runs: dict[str, list[dict[str, Any]]]) -> list[dict[str, str]]:
    out = []
    for row, rs in runs.items():
        good = sorted((r for r in rs if not r.get("failed")), key=lambda r: r["p99"])
        if not good:
            out.append({"case": row, "runs": f"0 ({len(rs)} failed)"})
            continue
        m = good[(len(good) - 1) // 2]
        by_mode: dict[str, list[tuple[int, int]]] = {}
        for mode, o, r in zip(m["modes"], m["offered"], m["received"], strict=False):
            by_mode.setdefault(mode, []).append((o, r))
        clients = "; ".join(_clients_cell(mode, counts) for mode, counts in by_mode.items())
        out.append({"case": row + ("" if m.get("fifo", True) else " (no FIFO)"), "cycles": str(m["cycles"]), "p50 us": _num(m["p50"]), "p99 us": _num(m["p99"]),
                    "p99.9 us": _num(m["p99.9"]), "max us": _num(m["max"]),
                    ">500us /10k": f"{m['late_per_10k']:.1f}", "skipped": str(m["skipped"]),
                    "exec p99 us": _num(m["exec_p99"]), "p99 of runs": " / ".join(_num(r["p99"]) for r in good),
                    "sent": str(m["sent"]), "outbox full": str(m["outbox_full"]), "clients": clients or "-"})
    return out


def cost_table(cost: dict[str, dict[str, Any]]) -> list[dict[str, str]]:
    n = cost["_records"]
    rows = []
    for row in COST_ROWS:
        c = cost[row]
        total = sum(c[k] * n[k] for k in ("frame", "signals", "node")) / sum(n.values())
        rows.append({"sink": row, "in the cycle: CPU ns/record": f"{c['cycle_cpu']:.0f}",
                     "in the cycle: p99 us/cycle": f"{c['cycle_p99_us']:.1f}",
                     "idle time: CPU ns/record": f"{c['idle_cpu']:.0f}",
                     "back to back: frame ns": f"{c['frame']:.0f}", "signals ns": f"{c['signals']:.0f}",
                     "node ns": f"{c['node']:.0f}", "mean ns/record": f"{total:.0f}",
                     "clients received / sent": (" / ".join(str(x) for x in c["received"]) + f" of {c['sent']}")
                     if "received" in c else "-"})
    return rows


def markdown(rows: list[dict[str, str]]) -> str:
    if not rows:
        return ""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(r.get(k, "") for k in keys) + " |" for r in rows]
    return "\n".join(lines)


def run(quick: bool = False) -> list[dict[str, str]]:
    """The lateness table (bench/run.py): 3 s once (quick), else 10 s three times."""
    return lateness_table(run_rows(ROWS, 3.0 if quick else 10.0, 1 if quick else 3))


def run_costs(quick: bool = False) -> list[dict[str, str]]:
    """The sink-cost table (bench/run.py)."""
    return cost_table(run_cost(1 if quick else 3))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="wall-clock seconds per lateness run")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rows", help="comma-separated lateness rows (default: all)")
    ap.add_argument("--no-cost", action="store_true", help="skip the sink-cost table")
    ap.add_argument("--json", help="write the raw results here")
    ap.add_argument("--normal", action="store_true",
                    help="normal scheduling for the lateness runs (default: the realtime settings, as a "
                         "bench rig runs: SCHED_FIFO, locked memory; on a shared guest normal scheduling "
                         "varies by milliseconds from run to run)")
    ap.add_argument("--config", type=Path, default=CONFIG,
                    help="the rig config of the lateness runs (default configs/emfs_full.yaml)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(run_lateness(args.child, args.seconds, realtime=not args.normal, config=args.config)))
        return 0
    rows = [r.strip() for r in args.rows.split(",")] if args.rows else list(ROWS)
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        ap.error(f"unknown rows {unknown}; rows: {', '.join(ROWS)}")
    runs = run_rows(rows, args.seconds, args.repeat, realtime=not args.normal, config=args.config)
    cost = {} if args.no_cost else run_cost(args.repeat)
    sched = "normal scheduling" if args.normal else "realtime (SCHED_FIFO 50)"
    print(f"## Loop lateness, {args.config.stem} at 1 kHz, wall clock, {sched}, {args.seconds:g} s x {args.repeat} "
          f"(cpus {os.cpu_count()})\n")
    print(markdown(lateness_table(runs)))
    if cost:
        print(f"\n## Sink cost per record on the loop thread ({cost['_records']} records of 2 s emfs_full)\n")
        print(markdown(cost_table(cost)))
    if args.json:
        Path(args.json).write_text(json.dumps({"lateness": runs, "cost": cost}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
