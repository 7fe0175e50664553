"""The real-time loop: RX -> nodes -> TX -> log, on an injected clock.

A process runs one or several *roles*. Each role is one endpoint on the bus (its own bus handle),
with its nodes, the messages it transmits (bound node outputs and rest-bus messages) and the
messages it expects from outside. Two roles in one process still talk only through CAN frames,
so a software-in-the-loop run sees exactly what a real ECU would see: quantisation, cycle times,
E2E and timeouts.

Each base cycle ``k`` (period ``P``), at the deadline ``t0 + k P``:

1. every role drains its bus: frames are restamped with the clock, E2E-checked, decoded into the
   role's signal store, logged; RX timeouts are evaluated;
2. the nodes that are due (``k`` a multiple of their period / ``P``) copy their inputs from the
   store, ``step(t, dt)``, and copy their outputs into the messages they feed;
3. the messages that are due by their cycle time are encoded (E2E counter and CRC) and sent;
4. node values and statistics are logged at their own rates.

The loop is single-threaded on purpose: a second Python thread would hold the GIL for up to the
interpreter's switch interval (5 ms) and ruin the cycle timing. Exceptions raised in any other
thread (python-can notifiers, user code) are captured with ``threading.excepthook`` and stop
the run from the main thread. SIGINT (Ctrl-C) sets a flag; the loop ends the cycle, closes the
log and returns normally, so the MCAP file is always complete.
"""

from __future__ import annotations

import json
import math
import signal
import threading
import time
from array import array
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

import can

from rig.bus import RigBus, filters_for, open_bus
from rig.clock import Clock, make_clock
from rig.codec import CompiledDatabase, CompiledMessage, compile_database
from rig.config import NodeConfig, RigConfig, SignalRef
from rig.dbc import load_dbc
from rig.e2e import E2EReceiver, E2EStatus, E2ETransmitter, e2e_spec
from rig.errors import CodecError, ConfigError, RigError, RunError
from rig.log.writer import RunLogWriter
from rig.model import Model
from rig.registry import resolve_model

LOG_CHUNK_SIZE = 128 * 1024
_E2E_GOOD = (E2EStatus.OK, E2EStatus.INITIAL)
#: ``Message.$e2e`` as nodes read it: the status's position in :class:`rig.e2e.E2EStatus`.
E2E_CODE: dict[E2EStatus, float] = {s: float(i) for i, s in enumerate(E2EStatus)}


def percentiles_us(values: Iterable[int]) -> dict[str, float]:
    """p50 / p99 / p99.9 / max of ns samples, in µs (nearest-rank)."""
    data = sorted(values)
    if not data:
        return {"p50": 0.0, "p99": 0.0, "p99.9": 0.0, "max": 0.0}
    n = len(data)

    def rank(q: float) -> float:
        return data[min(n - 1, max(0, math.ceil(q * n) - 1))] / 1000.0

    return {"p50": rank(0.50), "p99": rank(0.99), "p99.9": rank(0.999), "max": data[-1] / 1000.0}


@dataclass
class RunStats:
    """What a run did; printed at the end and logged on ``/rig/stats``."""

    cycles: int = 0
    period_ns: int = 0
    clock: str = ""
    lateness_ns: array[int] = field(default_factory=lambda: array("q"))
    exec_ns: array[int] = field(default_factory=lambda: array("q"))
    overruns: int = 0
    late_over_500us: int = 0
    frames_in: int = 0
    frames_in_local: int = 0  # of frames_in: sent by another role of this process (logged once, at TX)
    frames_out: int = 0
    frames_unknown: int = 0
    frames_ignored: int = 0
    error_frames: int = 0
    decode_errors: int = 0
    e2e: dict[str, int] = field(default_factory=dict)
    timeouts: int = 0
    sim_time_ns: int = 0
    wall_time_ns: int = 0
    stopped_by: str = "duration"

    def summary(self) -> dict[str, Any]:
        rtf = self.sim_time_ns / self.wall_time_ns if self.wall_time_ns else 0.0
        return {
            "clock": self.clock,
            "cycles": self.cycles,
            "period_us": self.period_ns / 1000,
            "sim_time_s": self.sim_time_ns / 1e9,
            "wall_time_s": self.wall_time_ns / 1e9,
            "real_time_factor": rtf,
            "lateness_us": percentiles_us(self.lateness_ns),
            "exec_us": percentiles_us(self.exec_ns),
            "overruns": self.overruns,
            "late_over_500us_per_10k": (1e4 * self.late_over_500us / self.cycles) if self.cycles else 0.0,
            "frames_in": self.frames_in,
            "frames_in_local": self.frames_in_local,
            "frames_out": self.frames_out,
            "frames_unknown": self.frames_unknown,
            "frames_ignored": self.frames_ignored,
            "error_frames": self.error_frames,
            "decode_errors": self.decode_errors,
            "e2e_errors": {k: v for k, v in self.e2e.items() if v and k not in ("OK", "INITIAL")},
            "timeouts": self.timeouts,
            "stopped_by": self.stopped_by,
        }

    def format(self) -> str:
        s = self.summary()
        lat, ex = s["lateness_us"], s["exec_us"]
        lines = [
            f"cycles {s['cycles']} at {s['period_us']:g} us ({s['clock']} clock), sim {s['sim_time_s']:.3f} s, "
            f"wall {s['wall_time_s']:.3f} s, {s['real_time_factor']:.1f}x real time, stopped by {s['stopped_by']}",
            f"lateness us  p50 {lat['p50']:8.1f}  p99 {lat['p99']:8.1f}  p99.9 {lat['p99.9']:8.1f}  max {lat['max']:8.1f}"
            f"   >500us per 10k: {s['late_over_500us_per_10k']:.1f}",
            f"exec us      p50 {ex['p50']:8.1f}  p99 {ex['p99']:8.1f}  p99.9 {ex['p99.9']:8.1f}  max {ex['max']:8.1f}"
            f"   overruns: {s['overruns']}",
            f"frames in {s['frames_in']} (from roles of this process {s['frames_in_local']}, not used here {s['frames_ignored']}, not in the DBC {s['frames_unknown']})"
            f"  out {s['frames_out']}  error frames "
            f"{s['error_frames']}  decode errors {s['decode_errors']}  E2E errors {s['e2e_errors'] or 0}  "
            f"timeouts {s['timeouts']}",
        ]
        return "\n".join(lines)


class _Lazy:
    """``schedule[k]`` computed on demand."""

    def __init__(self, fn: Any) -> None:
        self.fn = fn

    def __getitem__(self, k: int) -> Any:
        return self.fn(k)


class _Rx:
    """A message this role receives from the bus."""

    __slots__ = ("e2e", "last_ns", "local", "msg", "timed_out", "timeout_ns", "values")

    def __init__(self, msg: CompiledMessage, e2e: E2EReceiver | None, timeout_ns: int, values: dict[str, Any]) -> None:
        self.msg = msg
        self.e2e = e2e
        self.timeout_ns = timeout_ns
        self.values = values
        self.last_ns = 0
        self.timed_out = False
        self.local = False  # also transmitted by a role of this process: its signals are logged at TX


class _Tx:
    """A message this role transmits."""

    __slots__ = ("e2e", "every", "faults", "msg", "values")

    def __init__(self, msg: CompiledMessage, e2e: E2ETransmitter | None, every: int, values: dict[str, Any]) -> None:
        self.msg = msg
        self.e2e = e2e
        self.every = every
        self.values = values
        self.faults: list[list[Any]] = []  # [FaultConfig, announced]


class _Node:
    __slots__ = ("dt", "every", "inputs", "log_every", "model", "name", "outputs")

    def __init__(self, name: str, model: Model, every: int, dt: float, log_every: int) -> None:
        self.name = name
        self.model = model
        self.every = every
        self.dt = dt
        self.log_every = log_every
        self.inputs: list[tuple[str, dict[str, Any], str]] = []
        self.outputs: list[tuple[str, dict[str, Any], str, float, float]] = []


class _Role:
    def __init__(self, name: str, bus: RigBus) -> None:
        self.name = name
        self.bus = bus
        self.nodes: list[_Node] = []
        self.tx: list[_Tx] = []
        self.rx: dict[tuple[int, bool], _Rx] = {}
        self.own_ids: set[tuple[int, bool]] = set()
        # no RX timeout can expire before this time: receptions only move deadlines later, so the
        # per-message check runs only once it has passed (then it is worked out again)
        self.timeouts_after_ns = -1


@dataclass
class RunResult:
    stats: RunStats
    log_path: Path | None
    nodes: dict[str, Model]


def initial_value(sig: Any) -> float | int:
    """Physical start value of a cantools signal: GenSigStartValue, else 0 clamped into range."""
    init = getattr(sig, "initial", None)
    if isinstance(init, int | float) and not isinstance(init, bool):
        value: float | int = init
    else:
        value = 0
    lo, hi = sig.minimum, sig.maximum
    if lo is not None and value < lo:
        value = lo
    if hi is not None and value > hi:
        value = hi
    return value


class Rig:
    """A built run: databases compiled, buses open, nodes instantiated, ports bound.

    Use as a context manager; ``close()`` is safe twice::

        with Rig(load_config("configs/emfs_fuel.yaml")) as rig:
            result = rig.run()
    """

    def __init__(
        self,
        config: RigConfig,
        *,
        roles: list[str] | None = None,
        clock: Clock | None = None,
        bus: str | Mapping[str, Any] | None = None,
        log_path: str | Path | bool | None = True,
    ) -> None:
        self.config = config
        self._closed = False
        self._roles: list[_Role] = []
        self._log: RunLogWriter | None = None
        self.log_path: Path | None = None
        self.clock = clock or make_clock(config.clock, mode=config.wait_mode, spin_margin_ns=config.spin_margin_ns)
        wanted = roles or list(config.roles)
        for r in wanted:
            if r not in config.roles:
                raise ConfigError(f'{config.path}: unknown role "{r}" (defined: {", ".join(config.roles)}).')
        self.role_names = wanted
        self._load_databases()
        try:
            self._build(wanted, bus)
            self._open_log(log_path)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ build
    def _load_databases(self) -> None:
        self.databases: list[tuple[Path, CompiledDatabase, Any]] = []
        self.messages: dict[str, CompiledMessage] = {}
        self._db_messages: dict[str, Any] = {}
        for path in self.config.dbc_paths:
            db = load_dbc(path)
            compiled = compile_database(db, name=path.name)
            self.databases.append((path, compiled, db))
            for cm in compiled.messages:
                if cm.name in self.messages:
                    raise ConfigError(f'{self.config.path}: message "{cm.name}" is defined in more than one DBC ({path}).')
                self.messages[cm.name] = cm
                self._db_messages[cm.name] = db.get_message_by_name(cm.name)

    def _message(self, ref: SignalRef | str, where: str) -> CompiledMessage:
        name = ref.message if isinstance(ref, SignalRef) else ref
        msg = self.messages.get(name)
        if msg is None:
            raise ConfigError(f'{where}: unknown message "{name}" (DBC: {", ".join(p.name for p, _, _ in self.databases)}).')
        return msg

    def _check_signal(self, msg: CompiledMessage, signal_name: str, where: str) -> None:
        if signal_name not in msg.signal_names:
            raise ConfigError(
                f'{where}: unknown signal "{signal_name}" in message "{msg.name}" (signals: {", ".join(msg.signal_names)}).'
            )

    def _default_values(self, msg: CompiledMessage) -> dict[str, Any]:
        dbm = self._db_messages[msg.name]
        return {s.name: initial_value(s) for s in dbm.signals}

    def _instantiate(self, nc: NodeConfig) -> Model:
        where = self.config.where("nodes", nc.name)
        cls = resolve_model(nc.model, f"{where}.model")
        try:
            model = cls(nc.params)
        except RigError:
            raise
        except Exception as exc:  # a model's own constructor failing: name it, one line
            raise ConfigError(f"{where}: model {nc.model} failed to start: {type(exc).__name__}: {exc}") from exc
        if not isinstance(model, Model):
            raise ConfigError(f"{where}.model: {nc.model} is not a rig.model.Model.")
        for kind, ports, declared in (("inputs", nc.inputs, model.INPUTS), ("outputs", nc.outputs, model.OUTPUTS)):
            for port in ports:
                if port not in declared:
                    raise ConfigError(
                        f'{where}.{kind}: model {nc.model} has no {kind[:-1]} "{port}" (has: {", ".join(declared) or "none"}).'
                    )
        return model

    def _build(self, wanted: list[str], bus_override: str | Mapping[str, Any] | None) -> None:
        cfg = self.config
        period = cfg.period_ns
        tx_owner: dict[str, str] = {}
        # Which role transmits which message (outputs + rest bus), over ALL roles of the config:
        # a message another role sends is expected from outside when that role is not run here.
        for rname, rc in cfg.roles.items():
            for nname in rc.nodes:
                for port, ref in cfg.nodes[nname].outputs.items():
                    where = cfg.where("nodes", nname, "outputs", port)
                    msg = self._message(ref, where)
                    self._check_signal(msg, ref.signal, where)
                    prev = tx_owner.setdefault(msg.name, rname)
                    if prev != rname:
                        raise ConfigError(f'{where}: message "{msg.name}" is already sent by role "{prev}".')
            for mname, sigs in rc.rest_bus.items():
                where = cfg.where("roles", rname, "rest_bus", mname)
                msg = self._message(mname, where)
                for s in sigs:
                    self._check_signal(msg, s, where)
                prev = tx_owner.setdefault(msg.name, rname)
                if prev != rname:
                    raise ConfigError(f'{where}: message "{msg.name}" is already sent by role "{prev}".')
        local_tx = {m for m, r in tx_owner.items() if r in wanted}

        for rname in wanted:
            rc = cfg.roles[rname]
            spec = bus_override if bus_override is not None else (rc.bus if rc.bus is not None else cfg.bus)
            role = _Role(rname, open_bus(spec))
            self._roles.append(role)
            tx_by_name: dict[str, _Tx] = {}

            def tx_for(msg: CompiledMessage, where: str, role: _Role = role, tx_by_name: dict[str, _Tx] = tx_by_name) -> _Tx:
                tx = tx_by_name.get(msg.name)
                if tx is None:
                    cycle = msg.cycle_time_ms
                    if not cycle:
                        raise ConfigError(f'{where}: message "{msg.name}" has no GenMsgCycleTime; the rig cannot schedule it.')
                    cycle_ns = int(cycle) * 1_000_000
                    if cycle_ns % period:
                        raise ConfigError(
                            f'{where}: cycle time {cycle} ms of message "{msg.name}" is not a multiple of the base period {period // 1000} us.'
                        )
                    spec_ = e2e_spec(msg, self._db_messages[msg.name])
                    tx = _Tx(msg, E2ETransmitter(msg, spec_) if spec_ else None, cycle_ns // period, self._default_values(msg))
                    tx_by_name[msg.name] = tx
                    role.tx.append(tx)
                    role.own_ids.add((msg.frame_id, msg.is_extended_frame))
                return tx

            def rx_for(msg: CompiledMessage, where: str, role: _Role = role) -> _Rx:
                key = (msg.frame_id, msg.is_extended_frame)
                rx = role.rx.get(key)
                if rx is None:
                    timeout = cfg.rx_timeouts_ns.get(msg.name)
                    if timeout is None:
                        timeout = int(cfg.rx_timeout_factor * (msg.cycle_time_ms or 0) * 1_000_000)
                    spec_ = e2e_spec(msg, self._db_messages[msg.name])
                    values = self._default_values(msg)
                    values.update({"$valid": 0.0, "$timeout": 0.0, "$e2e": E2E_CODE[E2EStatus.INITIAL]})
                    rx = _Rx(msg, E2EReceiver(msg, spec_) if spec_ else None, timeout, values)
                    rx.local = msg.name in local_tx
                    role.rx[key] = rx
                return rx

            for mname, sigs in rc.rest_bus.items():
                tx = tx_for(self.messages[mname], cfg.where("roles", rname, "rest_bus", mname))
                tx.values.update(sigs)

            for nname in rc.nodes:
                nc = cfg.nodes[nname]
                model = self._instantiate(nc)
                every = nc.period_ns // period
                log_every = max(1, cfg.log.nodes_every_ns // nc.period_ns) if cfg.log.nodes_every_ns else 0
                node = _Node(nname, model, every, nc.period_ns / 1e9, log_every)
                for port, ref in nc.outputs.items():
                    where = cfg.where("nodes", nname, "outputs", port)
                    msg = self._message(ref, where)
                    tx = tx_for(msg, where)
                    sig = self._db_messages[msg.name].get_signal_by_name(ref.signal)
                    lo = -math.inf if sig.minimum is None else float(sig.minimum)
                    hi = math.inf if sig.maximum is None else float(sig.maximum)
                    node.outputs.append((port, tx.values, ref.signal, lo, hi))
                role.nodes.append(node)

            # inputs after all outputs of this role are known (a node may read a sibling's output)
            for node in role.nodes:
                nc = cfg.nodes[node.name]
                for port, ref in nc.inputs.items():
                    where = cfg.where("nodes", node.name, "inputs", port)
                    msg = self._message(ref, where)
                    if not ref.is_status:
                        self._check_signal(msg, ref.signal, where)
                    if msg.name in tx_by_name and not ref.is_status:
                        node.inputs.append((port, tx_by_name[msg.name].values, ref.signal))
                    else:
                        node.inputs.append((port, rx_for(msg, where).values, ref.signal))

            for tx in role.tx:
                for f in cfg.faults:
                    if f.message == tx.msg.name:
                        if f.signal is not None:
                            self._check_signal(tx.msg, f.signal, cfg.where("faults", f.message))
                        tx.faults.append([f, False])
            if role.bus.kernel_filtering:  # below Python: frames this role does not read never arrive
                role.bus.set_filters(filters_for(role.rx.keys()))
        self._tx_owner = tx_owner
        self._local_tx_ids = {(self.messages[m].frame_id, self.messages[m].is_extended_frame) for m in local_tx}

    def _open_log(self, log_path: str | Path | bool | None) -> None:
        cfg = self.config
        if log_path is False or log_path is None:
            return
        if log_path is True:
            if cfg.log.path is None:
                return
            stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ") if not self.clock.is_virtual else "virtual"
            log_path = cfg.log.path.format(name=cfg.name, stamp=stamp, roles="+".join(self.role_names))
        path = Path(log_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.log_path = path
        # 128 KiB chunks: closing one (compress + write) costs ~0.3 ms in the loop thread, against
        # ~1.3 ms for 512 KiB, for a file only 2 % larger (bench/bench_log.py).
        log = RunLogWriter(path, compression=cfg.log.compression, chunk_size=LOG_CHUNK_SIZE)
        self._log = log
        for dbc_path, _, _ in self.databases:
            log.add_attachment(f"dbc/{dbc_path.name}", dbc_path.read_bytes(), media_type="application/x-dbc")
        log.add_attachment(f"config/{cfg.path.name}", cfg.text.encode(), media_type="application/yaml")
        import cantools

        import rig

        log.add_metadata("run", {
            "name": cfg.name,
            "config": str(cfg.path),
            "roles": ",".join(self.role_names),
            "clock": "virtual" if self.clock.is_virtual else "wall",
            "period_ns": str(cfg.period_ns),
            "rig_version": rig.__version__,
            "python_can_version": can.__version__,
            "cantools_version": cantools.__version__,
        })
        for rname, d in self.describe().items():
            log.add_metadata(f"role/{rname}", {k: ",".join(v) for k, v in d.items()})
        for role in self._roles:
            for node in role.nodes:
                rows = node.model.params.table()
                log.add_metadata(f"params/{node.name}", {k: f"{v} [{u}] ({s})" for k, v, u, s in rows})

    # ------------------------------------------------------------------ access
    def describe(self) -> dict[str, dict[str, list[str]]]:
        """Per role run here: its nodes, the messages it sends (node outputs, rest bus) and the
        messages it expects from the bus (from another role here or from outside)."""
        out: dict[str, dict[str, list[str]]] = {}
        for role in self._roles:
            rest = set(self.config.roles[role.name].rest_bus)
            out[role.name] = {
                "nodes": [n.name for n in role.nodes],
                "sends": sorted(t.msg.name for t in role.tx if t.msg.name not in rest),
                "rest_bus": sorted(rest),
                "expects_local": sorted(r.msg.name for r in role.rx.values() if r.local),
                "expects_outside": sorted(r.msg.name for r in role.rx.values() if not r.local),
            }
        return out

    @property
    def nodes(self) -> dict[str, Model]:
        return {n.name: n.model for r in self._roles for n in r.nodes}

    # ------------------------------------------------------------------ run
    def run(self, duration_ns: int | None = None, *, progress: bool = False) -> RunResult:
        """Run until ``duration_ns`` (default: the config's), Ctrl-C, or a failure."""
        if self._closed:
            raise RunError(f"{self.config.path}: this rig is closed.")
        cfg = self.config
        duration_ns = duration_ns if duration_ns is not None else cfg.duration_ns
        period = cfg.period_ns
        clock = self.clock
        log = self._log
        stats = RunStats(period_ns=period, clock="virtual" if clock.is_virtual else "wall")
        e2e_counts = {s.name: 0 for s in E2EStatus}
        stats.e2e = e2e_counts
        max_cycles = None if duration_ns is None else duration_ns // period
        stop: list[str] = []
        thread_errors: list[tuple[str, BaseException]] = []

        def on_thread_exc(args: threading.ExceptHookArgs) -> None:
            if args.exc_value is not None:
                thread_errors.append((args.thread.name if args.thread else "?", args.exc_value))

        def on_sigint(signum: int, frame: FrameType | None) -> None:
            stop.append("SIGINT")

        old_hook = threading.excepthook
        threading.excepthook = on_thread_exc
        in_main = threading.current_thread() is threading.main_thread()
        old_sigint = signal.signal(signal.SIGINT, on_sigint) if in_main else None

        roles = self._roles
        clamp = cfg.out_of_range == "clamp"
        nodes_all = [n for role in roles for n in role.nodes]
        # what is due at each phase of the hyper-period, so a cycle does no modulo tests
        period_lcm = math.lcm(1, *(n.every for n in nodes_all), *(tx.every for r in roles for tx in r.tx))

        def due(ph: int) -> tuple[list[_Node], list[tuple[_Role, _Tx]]]:
            return ([n for n in nodes_all if ph % n.every == 0],
                    [(r, tx) for r in roles for tx in r.tx if ph % tx.every == 0])

        if period_lcm <= 20_000:
            schedule: Any = [due(ph) for ph in range(period_lcm)]
        else:  # unusual cycle-time mixes: work it out each cycle rather than hold a huge table
            schedule = _Lazy(due)
        lat_append = stats.lateness_ns.append
        exec_append = stats.exec_ns.append
        perf = time.perf_counter_ns
        known_ids = {(m.frame_id, m.is_extended_frame) for m in self.messages.values()}
        stats_every = max(1, cfg.log.stats_every_ns // period)
        wall_start = time.perf_counter_ns()
        t0 = clock.now_ns()
        epoch0 = clock.epoch_ns(t0)
        k = 0
        try:
            while max_cycles is None or k < max_cycles:
                deadline = t0 + k * period
                woke = clock.sleep_until(deadline)
                work_start = perf()  # execution time is always real CPU-bound time, whatever the clock
                late = woke - deadline
                lat_append(late)
                if late > 500_000:
                    stats.late_over_500us += 1
                t_rel = k * period  # the schedule's time, what models see
                log_ns = epoch0 + (woke - t0 if not clock.is_virtual else t_rel)

                # 1. RX
                for role in roles:
                    for frame in role.bus.drain():
                        self._receive(role, frame, log_ns, t_rel, stats, e2e_counts, known_ids)
                    if t_rel > role.timeouts_after_ns:
                        self._check_timeouts(role, t_rel, log_ns, stats)

                # 2. nodes
                t_s = t_rel / 1e9
                due_nodes, due_tx = schedule[k % period_lcm]
                for node in due_nodes:
                    model = node.model
                    mi = model.inputs
                    for port, src, key in node.inputs:
                        mi[port] = src[key]
                    try:
                        model.step(t_s, node.dt)
                    except RigError:
                        raise
                    except Exception as exc:
                        raise RunError(
                            f'{cfg.path}: node "{node.name}" failed at t={t_s:.6f} s: {type(exc).__name__}: {exc}'
                        ) from exc
                    mo = model.outputs
                    for port, dst, sig, lo, hi in node.outputs:
                        v = mo[port]
                        if not lo <= v <= hi:
                            if clamp and v == v:
                                v = lo if v < lo else hi
                            else:
                                raise RunError(
                                    f'{cfg.path}: node "{node.name}" output "{port}" at t={t_s:.6f} s: '
                                    f'Expected signal "{sig}" value {"greater than or equal to " + str(lo) if not v >= lo else "less than or equal to " + str(hi)}, but got {v}.'
                                )
                        dst[sig] = v
                    if log is not None and node.log_every and (k // node.every) % node.log_every == 0:
                        log.node(log_ns, node.name, {**mo, **model.states()})

                # 3. TX
                for role, tx in due_tx:
                    self._transmit(role, tx, t_rel, log_ns, stats)

                stats.cycles = k + 1
                exec_append(perf() - work_start)
                if clock.now_ns() > deadline + period:
                    stats.overruns += 1
                if log is not None and (k + 1) % stats_every == 0:
                    log.stats(log_ns, self._window_stats(stats, stats_every))
                if thread_errors:
                    name, err = thread_errors[0]
                    raise RunError(f"{cfg.path}: thread {name} failed: {type(err).__name__}: {err}") from err
                if stop:
                    stats.stopped_by = stop[0]
                    break
                k += 1
        finally:
            threading.excepthook = old_hook
            if in_main and old_sigint is not None:
                signal.signal(signal.SIGINT, old_sigint)
            stats.sim_time_ns = stats.cycles * period
            stats.wall_time_ns = time.perf_counter_ns() - wall_start
            if log is not None:
                end_ns = epoch0 + stats.sim_time_ns
                summary = stats.summary()
                log.stats(end_ns, {"final": True, **summary})
                log.add_metadata("run_stats", {k_: json.dumps(v) for k_, v in summary.items()})
        return RunResult(stats, self.log_path, self.nodes)

    @staticmethod
    def _window_stats(stats: RunStats, n: int) -> dict[str, Any]:
        return {
            "final": False,
            "cycles": stats.cycles,
            "lateness_us": percentiles_us(stats.lateness_ns[-n:]),
            "exec_us": percentiles_us(stats.exec_ns[-n:]),
            "overruns": stats.overruns,
            "frames_in": stats.frames_in,
            "frames_out": stats.frames_out,
            "decode_errors": stats.decode_errors,
            "timeouts": stats.timeouts,
        }

    def _check_timeouts(self, role: _Role, t_rel: int, log_ns: int, stats: RunStats) -> None:
        log = self._log
        earliest = None
        for rx in role.rx.values():
            if not rx.timeout_ns or rx.timed_out:
                continue
            if t_rel - rx.last_ns > rx.timeout_ns:
                rx.timed_out = True
                rx.values["$timeout"] = 1.0
                rx.values["$valid"] = 0.0
                stats.timeouts += 1
                if log is not None:
                    log.event(log_ns, "timeout", f'{role.name}: message "{rx.msg.name}" not received for '
                              f"{rx.timeout_ns / 1e6:g} ms", role=role.name, message=rx.msg.name)
            else:
                due = rx.last_ns + rx.timeout_ns
                earliest = due if earliest is None or due < earliest else earliest
        # timed-out messages are checked again once received (they reset their deadline)
        role.timeouts_after_ns = earliest if earliest is not None else (1 << 62)

    def _receive(self, role: _Role, frame: can.Message, log_ns: int, t_rel: int, stats: RunStats,
                 e2e_counts: dict[str, int], known_ids: set[tuple[int, bool]]) -> None:
        key = (frame.arbitration_id, frame.is_extended_id)
        if key in role.own_ids and not frame.is_error_frame:
            return  # our own frame echoed by the interface (udp_multicast delivers to itself)
        stats.frames_in += 1
        log = self._log
        data = bytes(frame.data)
        if key in self._local_tx_ids and not frame.is_error_frame:
            stats.frames_in_local += 1  # already on /can/tx: the log holds each bus frame once
        elif log is not None:
            log.frame(log_ns, "rx", frame.arbitration_id, data, is_extended=frame.is_extended_id, is_fd=frame.is_fd,
                      is_error=frame.is_error_frame, is_remote=frame.is_remote_frame,
                      bitrate_switch=frame.bitrate_switch, channel=role.name)
        if frame.is_error_frame:
            stats.error_frames += 1
            if log is not None:
                log.event(log_ns, "error_frame", f"{role.name}: error frame 0x{frame.arbitration_id:X}", role=role.name)
            return
        rx = role.rx.get(key)
        if rx is None:
            if key in known_ids:
                stats.frames_ignored += 1  # in the DBC, but no node of this role reads it
            else:
                stats.frames_unknown += 1
            return
        if rx.e2e is not None:
            status = rx.e2e.check(data)
            e2e_counts[status.name] += 1
            rx.values["$e2e"] = E2E_CODE[status]
            if status not in _E2E_GOOD:
                if rx.values["$valid"] and log is not None:
                    log.event(log_ns, "e2e", f'{role.name}: message "{rx.msg.name}" E2E {status.name}',
                              role=role.name, message=rx.msg.name, status=status.name)
                rx.values["$valid"] = 0.0
                return
        try:
            decoded = rx.msg.decode(data)
        except CodecError as exc:
            stats.decode_errors += 1
            if log is not None:
                log.event(log_ns, "decode", f"{role.name}: {exc}", role=role.name, message=rx.msg.name)
            return
        rx.values.update(decoded)
        rx.last_ns = t_rel
        if rx.timed_out and log is not None:
            log.event(log_ns, "timeout_end", f'{role.name}: message "{rx.msg.name}" received again',
                      role=role.name, message=rx.msg.name)
        if rx.timed_out:
            role.timeouts_after_ns = -1  # re-arm its timeout
        rx.timed_out = False
        rx.values["$timeout"] = 0.0
        rx.values["$valid"] = 1.0
        if log is not None and not rx.local:
            log.signals(log_ns, rx.msg.name, decoded)

    def _transmit(self, role: _Role, tx: _Tx, t_rel: int, log_ns: int, stats: RunStats) -> None:
        msg = tx.msg
        values, corrupt = tx.values, False
        if tx.faults:
            active = self._active_faults(role, tx, t_rel, log_ns)
            if any(f.action == "drop" for f in active):
                return
            forced = {f.signal: f.value for f in active if f.action == "set"}
            if forced:
                values = {**values, **forced}
            corrupt = any(f.action == "corrupt_crc" for f in active)
        try:
            data = tx.e2e.encode(values) if tx.e2e is not None else msg.encode(values)
        except CodecError as exc:
            raise RunError(f"{self.config.path}: role {role.name}: {exc}") from exc
        if corrupt and tx.e2e is not None:
            b = bytearray(data)
            b[tx.e2e.spec.crc_byte] ^= 0xFF
            data = bytes(b)
        frame = can.Message(arbitration_id=msg.frame_id, is_extended_id=msg.is_extended_frame, data=data,
                            is_fd=msg.is_fd, timestamp=t_rel / 1e9)
        role.bus.send(frame)
        stats.frames_out += 1
        log = self._log
        if log is not None:
            log.frame(log_ns, "tx", msg.frame_id, data, is_extended=msg.is_extended_frame, is_fd=msg.is_fd,
                      channel=role.name)
            log.signals(log_ns, msg.name, msg.decode(data))

    def _active_faults(self, role: _Role, tx: _Tx, t_rel: int, log_ns: int) -> list[Any]:
        active = []
        for entry in tx.faults:
            f = entry[0]
            if t_rel >= f.from_ns and (f.to_ns is None or t_rel < f.to_ns):
                active.append(f)
                if not entry[1]:
                    entry[1] = True
                    if self._log is not None:
                        detail = f" {f.signal}={f.value}" if f.action == "set" else ""
                        self._log.event(log_ns, "fault", f'{role.name}: injected {f.action}{detail} on "{f.message}"',
                                        role=role.name, message=f.message, action=f.action)
        return active

    # ------------------------------------------------------------------ close
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        errors: list[BaseException] = []
        if self._log is not None:
            try:
                self._log.close()
            except Exception as exc:
                errors.append(exc)
        for role in self._roles:
            for node in role.nodes:
                try:
                    node.model.close()
                except Exception as exc:
                    errors.append(exc)
            try:
                role.bus.close()
            except Exception as exc:
                errors.append(exc)
        if errors:
            raise RunError(f"{self.config.path}: closing failed: {errors[0]}") from errors[0]

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self.close()
