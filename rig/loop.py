"""The real-time loop: RX -> nodes -> hooks -> TX -> sinks, on an injected clock, running a plan.

A process runs one or several *roles* of a :class:`rig.binding.RunPlan`. Each role is one endpoint
on the bus (its own bus handle), with its nodes, the messages it transmits (bound node outputs and
rest-bus messages) and the messages it expects from outside. Two roles in one process still talk
only through CAN frames, so a software-in-the-loop run sees exactly what a real ECU would see:
quantisation, cycle times, E2E and timeouts. A gateway role forwards every frame between two buses.

Each base cycle ``k`` (period ``P``), at the deadline ``t0 + k P``:

1. every role drains its bus: frames are restamped with the clock, E2E-checked, decoded into the
   role's signal store and given to the sinks; RX timeouts are evaluated; gateways forward;
2. the nodes that are due (``k`` a multiple of their period / ``P``) copy their inputs from the
   store, ``step(t, dt)``, and copy their outputs into the messages they feed;
3. the per-cycle hooks see a read-only :class:`rig.view.RigView` (and may stop the run or inject
   faults);
4. the messages that are due by their cycle time are encoded (E2E counter and CRC), with the
   active faults applied, and sent;
5. node values and statistics go to the sinks at their own rates.

The loop can be driven: :meth:`Rig.run` (to an absolute time or for a duration) continues where
the last call stopped (cycle index and t0 kept), :meth:`Rig.step` runs ``n`` cycles,
:meth:`Rig.cycles` yields the view after each cycle, :meth:`Rig.stop` ends a run from a hook.

The loop is single-threaded on purpose: a second Python thread would hold the GIL for up to the
interpreter's switch interval (5 ms) and ruin the cycle timing. Exceptions raised in any other
thread (python-can notifiers, user code) are captured with ``threading.excepthook`` and stop
the run from the loop's thread. SIGINT (Ctrl-C) sets a flag; the loop ends the cycle and returns
with ``stopped_by: SIGINT``; the sinks are closed by :meth:`Rig.close`, so the MCAP file is always
complete and says why the run ended.
"""

from __future__ import annotations

import contextlib
import heapq
import math
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

import can

from rig.binding import (
    NodePlan,
    RolePlan,
    RunPlan,
    RxPlan,
    TxPlan,
    check_fault,
    plan_run,
    signal_range,
)
from rig.bus import RigBus, filters_for, open_bus
from rig.clock import Clock, make_clock
from rig.codec import CompiledMessage
from rig.config import RigConfig
from rig.e2e import ACCEPTED, E2EReceiver, E2ESpec, E2EStatus, E2ETransmitter
from rig.e2e_state import E2EState, E2EStateMachine
from rig.errors import BusError, CodecError, ConfigError, LogError, RigError, RunError
from rig.faults import Fault, FaultHandle, apply_counter, apply_frames, apply_values
from rig.model import Model, ModelEvent
from rig.realtime import RealtimeReport, RealtimeSession, RealtimeSettings
from rig.replay.feed import Feed
from rig.sinks import LOG_CHUNK_SIZE, McapSink, NodeInfo, PortInfo, RunInfo, Sink
from rig.stats import RunStats, percentiles_us
from rig.view import NodeView, RigView

__all__ = ["E2E_CODE", "LOG_CHUNK_SIZE", "Rig", "RunResult", "RunStats", "percentiles_us"]

#: ``Message.$e2e`` as nodes read it: the status's position in :class:`rig.e2e.E2EStatus`.
E2E_CODE: dict[E2EStatus, float] = {s: float(i) for i, s in enumerate(E2EStatus)}
#: the same, and whether a status's frame data are used (rig.e2e.ACCEPTED; the message's validity
#: is its E2E state machine's), by ``E2EStatus`` value: tuple reads in _receive (an Enum's hash is
#: Python code, ~0.2 us)
_E2E_CODES = tuple(E2E_CODE.values())
_E2E_USED = tuple(status in ACCEPTED for status in E2EStatus)
_NEVER = 1 << 62
#: how long before the previous cycle's drain a receive stamp may lie and still be believed [ns]
#: (frames left queued by the RX budget under a flood are that old at most, in practice)
_STAMP_LOOKBACK_NS = 1_000_000_000
#: a stall of the loop at least this long is always an ``overrun`` event (shorter ones rate-limited) [ns]
STALL_EVENT_NS = 20_000_000
#: frames read per role and cycle at most (a classic CAN bus carries ~9 a millisecond at 1 Mbit/s):
#: under a flood the rest wait for the next cycle (counted) and the loop keeps its schedule
RX_FRAMES_PER_CYCLE = 256
#: the time a wall-clock cycle keeps free of the sinks' idle work before its deadline [ns]: what one
#: record of it may overrun by, and the clock's own wake-up
IDLE_MARGIN_NS = 200_000

class _Lazy:
    """``schedule[k]`` computed on demand."""

    def __init__(self, fn: Callable[[int], Any]) -> None:
        self.fn = fn

    def __getitem__(self, k: int) -> Any:
        return self.fn(k)


class _Rx:
    """A message this role receives from the bus (its live store: signals and statuses)."""

    __slots__ = ("content_ok", "cycle_ns", "due_ns", "e2e", "last_ns", "local", "msg", "nnd_due_ns", "nnd_grace_ns", "nnd_left",
                 "observed", "range_check", "ranges", "sm", "timed_out", "timeout_ns", "values")

    def __init__(self, plan: RxPlan, period_ns: int) -> None:
        msg = plan.message
        self.msg = msg
        self.e2e = E2EReceiver(msg, plan.e2e, plan.e2e_settings) if plan.e2e else None
        # the message's E2E state (NODATA/INIT/VALID/INVALID): with E2E, $valid is VALID and good content
        self.sm = E2EStateMachine(plan.e2e_settings) if plan.e2e else None
        self.content_ok = True  # the last due frame decoded and was in its DBC ranges
        # NO_NEW_DATA is fed for each cycle of the sender without a frame, from nnd_grace_ns after
        # the last one (no earlier than the first frame; at most until nothing changes any more)
        self.nnd_due_ns = _NEVER
        self.nnd_left = 0
        self.nnd_grace_ns = 0  # set below, with the cycle time
        self.timeout_ns = plan.timeout_ns
        self.values: dict[str, Any] = {**plan.initial, "$valid": 0.0, "$timeout": 0.0,
                                       "$e2e": E2E_CODE[E2EStatus.INITIAL]}
        self.last_ns = 0
        self.timed_out = False
        self.local = plan.local  # also transmitted by a role of this process: its signals are logged at TX
        self.observed = plan.observed  # read by no port: timeouts are shown, not counted or logged
        skip = (plan.e2e.crc_signal, plan.e2e.counter_signal) if plan.e2e else ()
        self.ranges = {s.name: signal_range(plan.db_message, s.name) for s in plan.db_message.signals
                       if s.name not in skip}
        self.range_check = _range_checker(self.ranges)
        # the next genuine frame is due a cycle after the last good one, less a quarter cycle of
        # jitter (at least one base period); a bad frame before that is extra traffic on the id
        cycle_ns = int(msg.cycle_time_ms or 0) * 1_000_000
        self.due_ns = max(cycle_ns - cycle_ns // 4, period_ns) if cycle_ns else 0
        self.cycle_ns = cycle_ns
        # the first NO_NEW_DATA 1.5 cycles after the last frame, or later where the RX timeout is
        # wider (rx_timeout_factor, rx_timeouts_ms: the jitter a bench says it tolerates): the
        # silence then makes the state machine INVALID no earlier than the timeout fires
        to_invalid = plan.e2e_settings.window_size - plan.e2e_settings.min_ok_state_valid + 1
        self.nnd_grace_ns = max(cycle_ns + cycle_ns // 2, plan.timeout_ns - (to_invalid - 1) * cycle_ns)

    def received(self, t_rx: int) -> None:
        """A frame came when due at ``t_rx`` [ns of schedule time]: the RX deadlines move on."""
        if t_rx > self.last_ns:
            self.last_ns = t_rx
        if self.sm is not None and self.cycle_ns:
            self.nnd_due_ns = self.last_ns + self.nnd_grace_ns
            settings = self.sm.settings
            self.nnd_left = settings.window_size + settings.max_delta_counter


class _Tx:
    """A message this role transmits: values written by nodes, the last sent values, faults."""

    __slots__ = ("e2e", "every", "faults", "msg", "name", "plan", "ranges", "recent", "sent", "values")

    def __init__(self, plan: TxPlan) -> None:
        msg = plan.message
        self.plan = plan
        self.msg = msg
        self.name = str(msg.name)
        self.e2e = E2ETransmitter(msg, plan.e2e) if plan.e2e is not None else None
        self.every = plan.every
        self.values: dict[str, Any] = dict(plan.initial)
        # the last frame sent, decoded when looked at (what a receiver sees), for the view
        self.sent = _Sent(msg, plan.initial)
        self.faults: list[FaultHandle] = []
        self.ranges = {s.name: signal_range(plan.db_message, s.name) for s in plan.db_message.signals}
        self.recent: deque[bytes] = deque(maxlen=8)  # shared per id by the rig: what this process sent


class _Node:
    __slots__ = ("dt", "every", "inputs", "log_every", "model", "name", "outputs", "overrides", "plan")

    def __init__(self, plan: NodePlan, model: Model) -> None:
        self.plan = plan
        self.overrides: dict[str, float] = {}  # inputs forced by a test step, applied after the bound ones
        self.name = plan.name
        self.model = model
        self.every = plan.every
        self.dt = plan.dt_s
        self.log_every = plan.log_every
        self.inputs: list[tuple[str, dict[str, Any], str]] = []
        self.outputs: list[tuple[str, dict[str, Any], str, float, float]] = []


class _Role:
    def __init__(self, plan: RolePlan, bus: RigBus) -> None:
        self.name = plan.name
        self.plan = plan
        self.bus = bus
        self.gateway: RigBus | None = None
        self.gw_faults: dict[tuple[int, bool], list[FaultHandle]] = {}
        self.gw_shift: dict[tuple[int, bool], int] = {}  # counter offset a gateway counter fault carries
        self.nodes: list[_Node] = []
        self.tx: list[_Tx] = []
        self.rx: dict[tuple[int, bool], _Rx] = {}
        self.own_ids: set[tuple[int, bool]] = set()
        # no RX timeout can expire before this time: receptions only move deadlines later, so the
        # per-message check runs only once it has passed (then it is worked out again)
        self.timeouts_after_ns = -1
        self.fd_dropped = 0  # of bus.fd_frames_dropped, already counted


_FD_LENGTHS = frozenset((0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64))


def _frame_problem(frame: can.Message) -> str | None:
    """Why a frame from the bus cannot be a CAN frame, or None: ids, lengths, flags."""
    ident = frame.arbitration_id
    ext = frame.is_extended_id
    if not isinstance(ident, int) or ident < 0 or ident > (0x1FFFFFFF if ext or frame.is_error_frame else 0x7FF):
        kind = "extended" if ext else "standard"
        return f"{kind} frame id {ident!r} out of range (max 0x{0x1FFFFFFF if ext else 0x7FF:X})"
    n = len(frame.data) if frame.data is not None else 0
    if frame.is_fd:
        if n not in _FD_LENGTHS or frame.is_remote_frame:
            return f"CAN FD frame 0x{ident:X} with {n} data bytes{' and RTR' if frame.is_remote_frame else ''}"
    elif n > 8:
        return f"classic CAN frame 0x{ident:X} with {n} data bytes (max 8)"
    return None


def _range_checker(ranges: Mapping[str, tuple[float, float]]) -> Callable[[Mapping[str, Any]], str | None]:
    """A function of decoded values: the first signal outside its DBC range, or None (generated:
    one comparison chain, no loop)."""
    bounded = {n: r for n, r in ranges.items() if math.isfinite(r[0]) or math.isfinite(r[1])}
    if not bounded:
        return lambda values: None
    lines = ["def check(d):"]
    consts: dict[str, Any] = {}
    for i, (name, (lo, hi)) in enumerate(bounded.items()):
        consts[f"n{i}"], consts[f"lo{i}"], consts[f"hi{i}"] = name, lo, hi
        lines.append(f"    v = d[n{i}]")
        lines.append(f"    if not lo{i} <= v <= hi{i}:")
        lines.append(f"        return n{i}")
    lines.append("    return None")
    ns = dict(consts)
    exec(compile("\n".join(lines), "<rig.loop range check>", "exec"), ns)
    fn: Callable[[Mapping[str, Any]], str | None] = ns["check"]
    return fn


@dataclass(order=True)
class _Delayed:
    """A frame held back by a delay fault until ``due_ns`` (schedule time)."""

    due_ns: int
    seq: int
    role: _Role = field(compare=False)
    bus: RigBus = field(compare=False)
    frame: can.Message = field(compare=False)
    message: str = field(compare=False)
    decoded: Mapping[str, Any] | None = field(compare=False)


@dataclass
class RunResult:
    """What :meth:`Rig.run` returns: the statistics so far, the log path, the nodes' models."""

    stats: RunStats
    log_path: Path | None
    nodes: dict[str, Model]


Hook = Callable[[RigView], None]


class Rig:
    """A built run: buses open, nodes instantiated, ports bound, sinks started; then driven.

    Use as a context manager; ``close()`` (safe twice) ends the run in the sinks and closes them::

        with Rig(load_config("configs/emfs_fuel.yaml")) as rig:
            result = rig.run()

    ``config`` is a :class:`RigConfig` (bound here with ``roles``, ``bus``, ``observe``) or an
    already built :class:`RunPlan`. ``clock`` injects a clock (default: the plan's). ``log_path``:
    True for the config's ``log.path``, a path, or False/None for no MCAP file. ``sinks`` are more
    output sinks (:class:`rig.sinks.Sink`).
    """

    def __init__(
        self,
        config: RigConfig | RunPlan,
        *,
        roles: Sequence[str] | None = None,
        clock: Clock | None = None,
        bus: str | Mapping[str, Any] | None = None,
        log_path: str | Path | bool | None = True,
        sinks: Iterable[Sink] = (),
        observe: bool = False,
        rx_frames_per_cycle: int = RX_FRAMES_PER_CYCLE,
        feeds: Iterable[Feed] = (),
        realtime: RealtimeSettings | None = None,
    ) -> None:
        plan = config if isinstance(config, RunPlan) else plan_run(config, roles=roles, bus=bus, observe=observe)
        self.plan = plan
        self.config = plan.config
        if rx_frames_per_cycle < 1:
            raise ConfigError(f"rx_frames_per_cycle: expected a value greater than or equal to 1, but got {rx_frames_per_cycle}.")
        self.rx_frames_per_cycle = rx_frames_per_cycle
        self._closed = False
        self._roles: list[_Role] = []
        self._feeds: list[Feed] = []
        self._models: dict[str, Model] = {}
        self.sinks: list[Sink] = []
        self.log_path: Path | None = None
        self.clock = clock or make_clock(plan.clock.kind, mode=plan.clock.mode, spin_margin_ns=plan.clock.spin_margin_ns)
        self.role_names = plan.role_names
        self.messages: dict[str, CompiledMessage] = dict(plan.messages)
        self._hooks: list[Hook] = []
        self._stop_reason: str | None = None
        self._delayed: list[_Delayed] = []
        self._delayed_seq = 0
        self._k = 0  # the next cycle's index
        self._stamp_epoch_ns: int | None = None  # wall clock: epoch ns of schedule time 0 (see _rx_time)
        self._rx_lo_ns = -_NEVER  # receive stamps believed in this window [ns of schedule time]
        self._rx_hi_ns = 0
        self._t0: int | None = None
        self._epoch0 = 0
        self._log_ns = 0
        self._wall_ns = 0
        self._ended = False
        self._realtime: RealtimeSession | None = None
        self.realtime = RealtimeReport(enabled=False)
        self.stats = RunStats(period_ns=plan.period_ns, clock="virtual" if self.clock.is_virtual else "wall")
        self.stats.e2e = {s.name: 0 for s in E2EStatus}
        try:
            self._build()
            for feed in feeds:
                self._feeds.append(feed)
                feed.open(plan)
            self._open_sinks(log_path, sinks)
            self.view = self._make_view()
            for fc in plan.faults:
                self.inject(fc.fault, at_ns=fc.from_ns, until_ns=fc.to_ns, role=fc.role, where=fc.where.split(': ', 1)[-1])
            self.realtime = self._enter_realtime(self.config.realtime if realtime is None else realtime)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ build
    def _instantiate(self, np_: NodePlan) -> Model:
        where = self.config.where("nodes", np_.name)
        try:
            model = np_.model_class(np_.params)
        except ConfigError as exc:
            if str(exc).startswith(str(self.config.path)):
                raise
            raise ConfigError(f"{where}: {exc}") from exc
        except RigError:
            raise
        except Exception as exc:  # a model's own constructor failing: name it, one line
            raise ConfigError(f"{where}: model {np_.model} failed to start: {type(exc).__name__}: {exc}") from exc
        return model

    def _build(self) -> None:
        plan = self.plan
        # models first: a model that cannot start fails before any bus is open
        models = self._models
        for rp in plan.roles:
            for np_ in rp.nodes:
                models[np_.name] = self._instantiate(np_)
        for rp in plan.roles:
            role = _Role(rp, self._open_bus(rp.name, "bus", rp.bus))
            self._roles.append(role)
            if rp.gateway is not None:
                role.gateway = self._open_bus(rp.name, "gateway", rp.gateway)
            tx_by_name: dict[str, _Tx] = {}
            for tp in rp.tx:
                tx = _Tx(tp)
                tx_by_name[tx.name] = tx
                role.tx.append(tx)
                role.own_ids.add((tp.message.frame_id, tp.message.is_extended_frame))
            rx_by_name: dict[str, _Rx] = {}
            for xp in rp.rx:
                rx = _Rx(xp, plan.period_ns)
                role.rx[(xp.message.frame_id, xp.message.is_extended_frame)] = rx
                rx_by_name[xp.name] = rx
            for np_ in rp.nodes:
                node = _Node(np_, models[np_.name])
                role.nodes.append(node)
                for o in np_.outputs:
                    node.outputs.append((o.port, tx_by_name[o.ref.message].values, o.ref.signal, o.minimum, o.maximum))
                for i in np_.inputs:
                    src = tx_by_name[i.ref.message].values if i.source == "tx" else rx_by_name[i.ref.message].values
                    node.inputs.append((i.port, src, i.ref.signal))
            if role.bus.kernel_filtering and role.gateway is None:
                # below Python: unread frames never arrive; the ids the role sends pass too, so another
                # sender on them (an id conflict) is seen (no interface returns a socket's own frames)
                role.bus.set_filters(filters_for([*role.rx.keys(), *role.own_ids]))
        local = plan.local_tx
        self._local_tx_ids = {(plan.messages[m].frame_id, plan.messages[m].is_extended_frame) for m in local}
        # the last payloads each role of this process sent per id: a frame received on such an id is
        # ours (logged once, at TX) only if it is one of them; else another sender uses the id
        self._recent: dict[tuple[int, bool], deque[bytes]] = {k: deque(maxlen=8) for k in self._local_tx_ids}
        for role in self._roles:
            for tx in role.tx:
                tx.recent = self._recent[(tx.msg.frame_id, tx.msg.is_extended_frame)]
        self._event_counts: dict[tuple[str, str], int] = {}
        self._known = {(m.frame_id, m.is_extended_frame): m for m in plan.messages.values()}
        self._e2e_specs: dict[str, E2ESpec | None] = {x.name: x.e2e for r in plan.roles for x in r.rx}

    def _enter_realtime(self, settings: RealtimeSettings) -> RealtimeReport:
        """Apply the realtime settings once setup is done (models built, buses and log open, so
        ``gc.freeze`` keeps setup's objects out of the collector's way); logged as a ``realtime``
        event. A virtual-time run is a simulation: it runs as it is, with normal scheduling."""
        if not settings.enabled:
            return RealtimeReport(enabled=False)
        if self.clock.is_virtual:
            report = RealtimeReport(enabled=True, warnings=("not applied: the run is in virtual time",))
        else:
            self._realtime = RealtimeSession(settings, busy_wait=getattr(self.clock, "mode", "") == "spin")
            report = self._realtime.enter(helpers=[t for s in self.sinks for t in s.threads()])
        self._event(self.clock.epoch_ns(self.clock.now_ns()), "realtime", report.describe(), applied=list(report.applied),
                    warnings=list(report.warnings))
        return report

    def _open_bus(self, role: str, key: str, spec: str | Mapping[str, Any]) -> RigBus:
        try:
            return open_bus(spec)
        except BusError as exc:
            raise BusError(f"{self.config.where('roles', role, key)}: {exc}") from exc

    def _open_sinks(self, log_path: str | Path | bool | None, extra: Iterable[Sink]) -> None:
        cfg = self.config
        if log_path is True and cfg.log.path is not None:
            stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ") if not self.clock.is_virtual else "virtual"
            log_path = cfg.log.path.format(name=cfg.name, stamp=stamp, roles="+".join(self.role_names))
        if isinstance(log_path, str | Path):
            path = Path(log_path)
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise LogError(f"{cfg.path}: log: cannot create directory {path.parent}: {exc.strerror or exc}.") from None
            # on the wall clock the file is written by the writer's thread (no chunk closed inside
            # a cycle); in virtual time there is no deadline to keep and a second thread only
            # costs the loop (GIL hand-overs: ~10 % more CPU measured on fhev_engine_start)
            self.sinks.append(McapSink(path, compression=cfg.log.compression, chunk_size=LOG_CHUNK_SIZE,
                                       background=not self.clock.is_virtual))
            self.log_path = path
        self.sinks.extend(extra)
        info = self.run_info()
        for s in self.sinks:
            s.start(info)
        self._bind_sinks()

    def _bind_sinks(self) -> None:
        self._s_frame = [s.frame for s in self.sinks]
        self._s_signals = [s.signals for s in self.sinks]
        self._s_node = [s.node for s in self.sinks]
        self._s_stats = [s.stats for s in self.sinks]
        self._s_event = [s.event for s in self.sinks]
        # only the sinks that have work to do in the loop's idle time (Sink.idle overridden)
        self._s_idle = [s.idle for s in self.sinks if type(s).idle is not Sink.idle]

    def add_sink(self, sink: Sink) -> None:
        """One more output sink (started now with :meth:`run_info`)."""
        sink.start(self.run_info())
        self.sinks.append(sink)
        self._bind_sinks()

    def run_info(self) -> RunInfo:
        """What the run is, as sinks get it."""
        import cantools

        import rig

        plan = self.plan
        nodes = []
        for role in self._roles:
            for node, np_ in zip(role.nodes, role.plan.nodes, strict=True):
                bound = {i.port: str(i.ref) for i in np_.inputs} | {o.port: str(o.ref) for o in np_.outputs}
                inputs = np_.model_class.declared_ports(np_.params)[0]
                ports = {p: PortInfo("input" if p in inputs else "output", port.unit, bound.get(p, ""))
                         for p, port in np_.ports.items()}
                sample = {**node.model.outputs, **node.model.states()} if np_.log_every else {}
                nodes.append(NodeInfo(node.name, np_.model, tuple(node.model.params.table()), ports, sample))
        return RunInfo(
            name=self.config.name,
            config_path=self.config.path,
            config_text=self.config.text,
            roles=tuple(self.role_names),
            clock="virtual" if self.clock.is_virtual else "wall",
            period_ns=plan.period_ns,
            versions={"rig": rig.__version__, "python_can": can.__version__, "cantools": cantools.__version__},
            dbc_files={d.path.name: d.path.read_bytes() for d in plan.databases},
            role_summary=plan.summary(),
            nodes=tuple(nodes),
            signals=self._logged_signals(),
            stats_sample=RunStats(period_ns=plan.period_ns, clock="virtual").window(),
        )

    def _logged_signals(self) -> dict[str, tuple[str, ...]]:
        """The messages whose signals sinks get (sent here, or received from outside): name -> signals."""
        messages = {tx.name: tx.message for r in self.plan.roles for tx in r.tx}
        messages.update((str(rx.message.name), rx.message) for r in self.plan.roles for rx in r.rx if not rx.local)
        return {name: m.signal_names for name, m in sorted(messages.items())}

    def _make_view(self) -> RigView:
        stores: dict[str, Mapping[str, Any]] = {}
        for role in self._roles:  # what a receiver here sees, bound receivers first
            for rx in sorted(role.rx.values(), key=lambda r: r.observed):
                stores.setdefault(str(rx.msg.name), rx.values)
        for role in self._roles:
            for tx in role.tx:
                stores.setdefault(tx.name, tx.sent)
        nodes = {n.name: NodeView(n.name, _ReadOnly(n.model.inputs), _ReadOnly(n.model.outputs), n.model.states)
                 for r in self._roles for n in r.nodes}
        return RigView(stores, nodes, self.plan.period_ns)

    # ------------------------------------------------------------------ access
    def describe(self) -> dict[str, dict[str, list[str]]]:
        """Per role run here: its nodes, the messages it sends (node outputs, rest bus) and the
        messages it expects from the bus (from another role here or from outside)."""
        return self.plan.summary()

    @property
    def nodes(self) -> dict[str, Model]:
        return {n.name: n.model for r in self._roles for n in r.nodes}

    @property
    def t_ns(self) -> int:
        """Schedule time of the next cycle [ns]."""
        return self._k * self.plan.period_ns

    def test_record(self, kind: str, record: Mapping[str, Any]) -> None:
        """Give a test-sequence record ("step", "measurement", "case") to every sink, at the log time
        of the current cycle (of the last one run, outside a hook)."""
        for s in self.sinks:
            s.test_record(self._log_ns, kind, record)

    def attach(self, name: str, data: bytes, media_type: str = "application/octet-stream") -> None:
        """A file that belongs to the run (the sequence it ran), for every sink."""
        for s in self.sinks:
            s.attachment(name, data, media_type)

    def add_hook(self, hook: Hook) -> Hook:
        """Call ``hook(view)`` every cycle in the loop thread, after the nodes and before TX."""
        self._hooks.append(hook)
        return hook

    def remove_hook(self, hook: Hook) -> None:
        self._hooks.remove(hook)

    def stop(self, reason: str = "stop") -> None:
        """End the current :meth:`run` after this cycle (from a hook); ``stopped_by`` is ``reason``."""
        self._stop_reason = reason

    # ------------------------------------------------------------------ node inputs
    def override_input(self, node: str, port: str, value: float) -> None:
        """Force a node input to ``value`` [the port's unit] from the next step until
        :meth:`release_input`; a bound input keeps its DBC range (one-line ConfigError)."""
        n = self._node(node)
        np_ = n.plan
        ports = np_.model_class.declared_ports(np_.params)[0]
        if port not in ports:
            raise ConfigError(f'{self.config.path}: node "{node}" has no input "{port}" (inputs: {", ".join(ports)}).')
        v = float(value)
        binding = next((i for i in np_.inputs if i.port == port), None)
        if binding is not None and not binding.ref.is_status:
            lo, hi = signal_range(self.plan.db_messages[binding.ref.message], binding.ref.signal)
            if not lo <= v <= hi:
                side = f"greater than or equal to {lo:g}" if not v >= lo else f"less than or equal to {hi:g}"
                raise ConfigError(f'{self.config.path}: node "{node}" input "{port}": Expected signal '
                                  f'"{binding.ref.signal}" value {side} in message "{binding.ref.message}", but got {v:g}.')
        elif v != v:
            raise ConfigError(f'{self.config.path}: node "{node}" input "{port}": expected a number, but got nan.')
        n.overrides[port] = v

    def release_input(self, node: str, port: str) -> None:
        """The input follows its binding again (safe when it is not overridden)."""
        self._node(node).overrides.pop(port, None)

    def _node(self, name: str) -> _Node:
        for r in self._roles:
            for n in r.nodes:
                if n.name == name:
                    return n
        raise ConfigError(f'{self.config.path}: unknown node "{name}" (run here: {", ".join(self.nodes)}).')

    # ------------------------------------------------------------------ faults
    def inject(self, fault: Fault, *, at_ns: int | None = None, until_ns: int | None = None,
               role: str | None = None, where: str = "inject") -> FaultHandle:
        """Start ``fault`` at ``at_ns`` (schedule time; default: the next cycle) until ``until_ns``
        or the handle's ``clear()``, in ``role`` (default: the message's sender here, else the
        gateway roles). Raises ConfigError when it could never act."""
        roles = check_fault(self.plan, fault, f"{self.config.path}: {where}", role)
        start = self.t_ns if at_ns is None else at_ns
        if until_ns is not None and until_ns <= start:
            raise ConfigError(f"{self.config.path}: {where}: expected until_ns greater than {start}, but got {until_ns}.")
        handle = FaultHandle(fault, start, until_ns, roles, _clear=self._clear_fault)
        sender = getattr(fault, "sender", None)
        for r in self._roles:
            if r.name not in roles:
                continue
            if r.gateway is not None:
                for key, msg in self._known.items():
                    senders = self.plan.db_messages[msg.name].senders or ()
                    if fault.message == msg.name or (fault.message is None and sender in senders):
                        r.gw_faults.setdefault(key, []).append(handle)
                continue
            for tx in r.tx:
                if tx.name == fault.message or (fault.message is None and (
                        sender == r.name or sender in (tx.plan.db_message.senders or ()))):
                    tx.faults.append(handle)
        return handle

    def _clear_fault(self, handle: FaultHandle) -> None:
        self._end_fault(handle, self._log_ns)
        for role in self._roles:
            for tx in role.tx:
                if handle in tx.faults:
                    tx.faults.remove(handle)
            for lst in role.gw_faults.values():
                if handle in lst:
                    lst.remove(handle)

    def _start_fault(self, handle: FaultHandle, log_ns: int) -> None:
        handle.started = True
        f = handle.fault
        self._event(log_ns, "fault", f"{', '.join(handle.where)}: injected {f.describe()}",
                    role=",".join(handle.where), message=f.message or "", action=f.KIND)

    def _end_fault(self, handle: FaultHandle, log_ns: int) -> None:
        if handle.ended:
            return
        handle.ended = True
        if handle.started:
            f = handle.fault
            self._event(log_ns, "fault_end", f"{', '.join(handle.where)}: cleared {f.describe()}",
                        role=",".join(handle.where), message=f.message or "", action=f.KIND)

    def _active(self, handles: list[FaultHandle], t_rel: int, log_ns: int) -> list[FaultHandle]:
        active = []
        for h in list(handles):
            if h.active(t_rel):
                if not h.started:
                    self._start_fault(h, log_ns)
                active.append(h)
            elif h.ended or (h.until_ns is not None and t_rel >= h.until_ns):
                self._end_fault(h, log_ns)
                handles.remove(h)
        return active

    def _model_events(self, node: str, events: list[ModelEvent], log_ns: int) -> None:
        """Log what a node's step reported (:class:`rig.model.ModelEvent`) and empty its list."""
        for e in events:
            fields = {**e.fields, "node": node, "what": e.kind, "t_model_s": e.t_s}
            for ev in self._s_event:
                ev(log_ns, "model", f"{node}: {e.text}", fields)
        events.clear()

    def _event(self, log_ns: int, kind: str, text: str, **fields: Any) -> None:
        for ev in self._s_event:
            ev(log_ns, kind, text, fields)

    # ------------------------------------------------------------------ run
    def run(self, duration_ns: int | None = None, *, until_ns: int | None = None) -> RunResult:
        """Run to schedule time ``until_ns``, or for ``duration_ns`` from where the last call stopped
        (default: to the config's duration, or until stopped), Ctrl-C, :meth:`stop` or a failure."""
        period = self.plan.period_ns
        if until_ns is not None:
            end_k: int | None = until_ns // period
        elif duration_ns is not None:
            end_k = self._k + duration_ns // period
        elif self.plan.duration_ns is not None:
            end_k = self.plan.duration_ns // period
        else:
            end_k = None
        self._loop(end_k)
        return RunResult(self.stats, self.log_path, self.nodes)

    def step(self, n: int = 1) -> RigView:
        """Run ``n`` cycles (fewer if stopped); the view after the last one."""
        self._loop(self._k + n)
        return self.view

    def cycles(self, until_ns: int | None = None) -> Iterator[RigView]:
        """Run cycle by cycle, yielding the view after each, until ``until_ns`` or a stop."""
        period = self.plan.period_ns
        while until_ns is None or self._k < until_ns // period:
            self._loop(self._k + 1)
            yield self.view
            if self._stop_reason is not None or self._ended:
                return

    def _loop(self, end_k: int | None) -> None:
        if self._closed:
            raise RunError(f"{self.config.path}: this rig is closed.")
        plan = self.plan
        period = plan.period_ns
        clock = self.clock
        stats = self.stats
        e2e_counts = stats.e2e
        self._stop_reason = None
        stop: list[str] = []
        thread_errors: list[tuple[str, BaseException]] = []

        def on_thread_exc(args: threading.ExceptHookArgs) -> None:
            if args.exc_value is not None:
                thread_errors.append((args.thread.name if args.thread else "?", args.exc_value))

        def on_signal(signum: int, frame: FrameType | None) -> None:
            stop.append(signal.Signals(signum).name)  # SIGINT (Ctrl-C) or SIGTERM: end the cycle, stop

        old_hook = threading.excepthook
        threading.excepthook = on_thread_exc
        in_main = threading.current_thread() is threading.main_thread()
        old_handlers = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)} if in_main else {}

        roles = self._roles
        feeds = self._feeds
        clamp = self.config.out_of_range == "clamp"
        nodes_all = [n for role in roles for n in role.nodes]
        gateways = [r for r in roles if r.gateway is not None]
        endpoints = [r for r in roles if r.gateway is None]
        # what is due at each phase of the hyper-period, so a cycle does no modulo tests
        period_lcm = math.lcm(1, *(n.every for n in nodes_all), *(tx.every for r in roles for tx in r.tx))

        def due(ph: int) -> tuple[list[_Node], list[tuple[_Role, _Tx]]]:
            return ([n for n in nodes_all if ph % n.every == 0],
                    [(r, tx) for r in roles for tx in r.tx if ph % tx.every == 0])

        if period_lcm <= 20_000:
            schedule: Any = [due(ph) for ph in range(period_lcm)]
        else:  # unusual cycle-time mixes: work it out each cycle rather than hold a huge table
            schedule = _Lazy(due)
        record_cycle = stats.record_cycle
        perf = time.perf_counter_ns
        stats_every = max(1, self.config.log.stats_every_ns // period)
        next_stats_k = (self._k // stats_every + 1) * stats_every
        s_node = self._s_node
        s_stats = self._s_stats
        hooks = self._hooks
        view = self.view
        budget = self.rx_frames_per_cycle
        wall_start = perf()
        if self._t0 is None:
            self._t0 = clock.now_ns()
            self._epoch0 = clock.epoch_ns(self._t0)
        t0, epoch0 = self._t0, self._epoch0
        virtual = clock.is_virtual
        # wall clock: frames carry their receive stamps (epoch s); RX deadlines are judged on them
        self._stamp_epoch_ns = None if virtual else epoch0
        skip_missed = not virtual and self.config.overrun == "skip"
        clock_now = clock.now_ns
        collect_in_slack = self._realtime.collect_in_slack if self._realtime is not None else None
        s_idle = self._s_idle
        read_now = skip_missed or collect_in_slack is not None or (bool(s_idle) and not virtual)
        k = self._k
        try:
            while end_k is None or k < end_k:
                deadline = t0 + k * period
                if read_now:  # one clock reading for both
                    now = clock_now()
                    if skip_missed and (behind := now - deadline) >= period:
                        # the loop stalled past whole cycles: drop them, keep the schedule's phase
                        missed = behind // period if end_k is None else min(behind // period, end_k - 1 - k)
                        if missed > 0:
                            self._skip_cycles(k, missed, behind, epoch0 + behind + k * period, stats)
                            k += missed
                            deadline = t0 + k * period
                    if collect_in_slack is not None:
                        collect_in_slack(deadline - now)
                if s_idle:  # the sinks' deferred work, in the time left before this cycle
                    if virtual:
                        for fi in s_idle:
                            fi(None)
                    else:
                        if collect_in_slack is not None:
                            now = clock_now()
                        idle_ns = deadline - now - IDLE_MARGIN_NS
                        if idle_ns > 0:
                            for fi in s_idle:
                                fi(idle_ns)
                woke = clock.sleep_until(deadline)
                work_start = perf()  # execution time is always real CPU-bound time, whatever the clock
                late = woke - deadline
                t_rel = k * period  # the schedule's time, what models see
                log_ns = epoch0 + (t_rel if virtual else woke - t0)
                if not virtual:  # receive stamps outside this window are on another time base
                    self._rx_lo_ns = self._rx_hi_ns - _STAMP_LOOKBACK_NS
                    self._rx_hi_ns = woke - t0 + period

                # 0. feeds (replayed frames): sent before RX, so this cycle receives what is due
                for feed in feeds:
                    self._feed(feed, t_rel, log_ns, stats)

                # 1. RX
                for role in endpoints:
                    try:
                        frames = role.bus.drain(budget)
                    except BusError as exc:  # a malformed datagram, a bus gone: counted, the run goes on
                        stats.frames_bad += 1
                        self._limited(log_ns, "bus_error", role.name, str(exc), role=role.name)
                        frames = []
                    if len(frames) >= budget:
                        stats.rx_deferred += 1  # the rest next cycle: the loop keeps its schedule
                    if role.bus.fd_frames_dropped != role.fd_dropped:
                        self._fd_dropped(role, log_ns, stats)
                    for frame in frames:
                        self._receive(role, frame, log_ns, t_rel, stats, e2e_counts)
                    if t_rel > role.timeouts_after_ns:
                        self._check_timeouts(role, t_rel, log_ns, stats)
                for role in gateways:
                    self._forward(role, t_rel, log_ns, stats)

                # 2. nodes
                t_s = t_rel / 1e9
                due_nodes, due_tx = schedule[k % period_lcm]
                for node in due_nodes:
                    model = node.model
                    mi = model.inputs
                    for port, src, key in node.inputs:
                        mi[port] = src[key]
                    if node.overrides:
                        mi.update(node.overrides)
                    try:
                        model.step(t_s, node.dt)
                    except RigError:
                        raise
                    except Exception as exc:
                        raise RunError(
                            f'{self.config.path}: node "{node.name}" failed at t={t_s:.6f} s: {type(exc).__name__}: {exc}'
                        ) from exc
                    mo = model.outputs
                    for port, dst, sig, lo, hi in node.outputs:
                        v = mo[port]
                        if not lo <= v <= hi:
                            if clamp and v == v:
                                v = lo if v < lo else hi
                            else:
                                raise RunError(
                                    f'{self.config.path}: node "{node.name}" output "{port}" at t={t_s:.6f} s: '
                                    f'Expected signal "{sig}" value {"greater than or equal to " + str(lo) if not v >= lo else "less than or equal to " + str(hi)}, but got {v}.'
                                )
                        dst[sig] = v
                    if model.pending_events:
                        self._model_events(node.name, model.pending_events, log_ns)
                    if s_node and node.log_every and (k // node.every) % node.log_every == 0:
                        values = {**mo, **model.states()}
                        for fn in s_node:
                            fn(log_ns, node.name, values)

                # 3. hooks (inside a hook, t_ns is this cycle's: a fault injected now acts at its TX)
                if hooks:
                    view.cycle, view.t_ns = k, t_rel
                    self._k, self._log_ns = k, log_ns
                    for hook in hooks:
                        try:
                            hook(view)
                        except RigError:
                            raise
                        except Exception as exc:
                            name = getattr(hook, "__qualname__", repr(hook))
                            raise RunError(f"{self.config.path}: hook {name} failed at t={t_s:.6f} s: "
                                           f"{type(exc).__name__}: {exc}") from exc

                # 4. TX
                for role, tx in due_tx:
                    if tx.faults:
                        self._transmit_faulty(role, tx, t_rel, log_ns, stats)
                    else:
                        self._transmit(role, tx, t_rel, log_ns, stats)
                if self._delayed and self._delayed[0].due_ns <= t_rel:
                    self._send_delayed(t_rel, log_ns, stats)

                k += 1
                stats.cycles = k
                record_cycle(late, perf() - work_start)
                if clock.now_ns() > deadline + period:
                    stats.overruns += 1
                if s_stats and k >= next_stats_k:  # skipped cycles may jump over a multiple
                    next_stats_k = (k // stats_every + 1) * stats_every
                    window = stats.window()
                    for fst in s_stats:
                        fst(log_ns, window)
                if thread_errors:
                    name, err = thread_errors[0]
                    raise RunError(f"{self.config.path}: thread {name} failed: {type(err).__name__}: {err}") from err
                if stop or self._stop_reason is not None:
                    stats.stopped_by = stop[0] if stop else str(self._stop_reason)
                    self._event(log_ns, "stop", f"run stopped by {stats.stopped_by}", reason=stats.stopped_by)
                    break
            else:
                stats.stopped_by = "duration" if end_k is not None else stats.stopped_by
        except BaseException as exc:
            # the log says how and why the run ended, always
            now_ns = epoch0 + k * period if virtual else clock.epoch_ns(clock.now_ns())
            if isinstance(exc, KeyboardInterrupt):
                stats.stopped_by = "SIGINT"
            else:
                stats.stopped_by = "log error" if isinstance(exc, LogError) else "error"
                stats.error = " ".join(f"{type(exc).__name__}: {exc}".split())
            for sink in list(self.sinks):
                # a sink that fails now (a full disk) must not hide why the run ended
                with contextlib.suppress(Exception):
                    sink.event(now_ns, "error", stats.error or stats.stopped_by, {"reason": type(exc).__name__})
            if isinstance(exc, LogError):  # a sink failed mid-run: the run failed (exit 1), the log says so
                raise RunError(f"{self.config.path}: logging failed at t={k * period / 1e9:.6f} s: {exc}") from exc
            raise
        finally:
            self._k = k
            self._log_ns = epoch0 + k * period if virtual else clock.epoch_ns(clock.now_ns())
            threading.excepthook = old_hook
            for sig, old in old_handlers.items():
                signal.signal(sig, old)
            stats.sim_time_ns = stats.cycles * period
            stats.rx_dropped = sum(bus.rx_dropped for r in self._roles for bus in (r.bus, r.gateway)
                                   if bus is not None)
            self._wall_ns += perf() - wall_start
            stats.wall_time_ns = self._wall_ns

    def _check_timeouts(self, role: _Role, t_rel: int, log_ns: int, stats: RunStats) -> None:
        """RX deadlines that passed: NO_NEW_DATA for E2E messages whose sender missed a cycle, RX
        timeouts; then the earliest deadline still ahead (the check runs again only after it)."""
        earliest = _NEVER
        for rx in role.rx.values():
            if rx.nnd_due_ns != _NEVER:
                if t_rel > rx.nnd_due_ns:
                    self._no_new_data(log_ns, role, rx, t_rel)
                earliest = min(earliest, rx.nnd_due_ns)
            if not rx.timeout_ns or rx.timed_out:
                continue
            if t_rel - rx.last_ns > rx.timeout_ns:
                rx.timed_out = True
                rx.values["$timeout"] = 1.0
                rx.values["$valid"] = 0.0
                if not rx.observed:
                    stats.timeouts += 1
                    self._event(log_ns, "timeout", f'{role.name}: message "{rx.msg.name}" not received for '
                                f"{rx.timeout_ns / 1e6:g} ms", role=role.name, message=rx.msg.name)
            else:
                earliest = min(earliest, rx.last_ns + rx.timeout_ns)
        # timed-out messages are checked again once received (they reset their deadline)
        role.timeouts_after_ns = earliest

    def _rx_time(self, frame: can.Message, t_rel: int) -> int:
        """When *frame* was received [ns of schedule time]: its receive stamp (the kernel's, for
        SocketCAN and UDP) where it is plausible, else the cycle's time ``t_rel``.

        After a stall of the loop, the frames queued meanwhile carry the times they really came,
        so an ECU that sent every frame is not taken for a lost one. A stamp is plausible between
        ``_STAMP_LOOKBACK_NS`` before the previous cycle's drain and one period after this cycle's
        wake-up; a bus that stamps on another time base (hardware counters, a sender's schedule,
        a stepped clock) falls outside and gets the cycle's time, as every frame did before.
        """
        epoch = self._stamp_epoch_ns
        ts = frame.timestamp
        if epoch is None or not isinstance(ts, float | int):
            return t_rel
        rel = int(ts * 1e9) - epoch if ts == ts and abs(ts) < 1e11 else -_NEVER
        return rel if self._rx_lo_ns <= rel <= self._rx_hi_ns else t_rel

    def _skip_cycles(self, k: int, missed: int, behind_ns: int, log_ns: int, stats: RunStats) -> None:
        """``overrun: skip``: the loop is ``behind_ns`` late for cycle ``k``; ``missed`` cycles are
        dropped (not run, counted, one event per stall) and the next runs on the schedule's phase.

        A stall of :data:`STALL_EVENT_NS` or more is always logged; shorter ones (a loop that keeps
        overrunning on a slow machine) are rate-limited like other floods of events."""
        stats.cycles_skipped += missed
        stats.overrun_events += 1
        t_s = k * self.plan.period_ns / 1e9
        text = f"loop {behind_ns / 1e6:.1f} ms behind its schedule at t={t_s:.6f} s: {missed} cycle(s) skipped"
        fields = {"skipped": missed, "behind_us": behind_ns / 1000, "policy": "skip", "t_s": t_s}
        if behind_ns >= STALL_EVENT_NS:
            self._event(log_ns, "overrun", text, count=stats.overrun_events, **fields)
        else:
            self._limited(log_ns, "overrun", "loop", text, **fields)

    def _receive(self, role: _Role, frame: can.Message, log_ns: int, t_rel: int, stats: RunStats,
                 e2e_counts: dict[str, int]) -> None:
        """One frame from the bus: checked as untrusted input, then E2E, decode, DBC range.

        A bad frame is counted, logged as what it is and dropped: the run goes on. The receive
        state of a message (``$valid``) follows the frames its sender is due to send: a frame that
        fails its checks while the next genuine frame is due (from ``cycle - tolerance`` after the
        last good one) invalidates the message until a good frame comes (the last good values are
        held, never the bad ones); a bad frame before that is extra traffic on the id (garbage, a
        spoofer): counted and logged, ignored, and the E2E counter state is kept.
        """
        stats.frames_in += 1
        problem = _frame_problem(frame)
        if problem is None and frame.is_fd and not role.bus.is_fd:
            problem = f"CAN FD frame 0x{frame.arbitration_id:X} on a classic CAN bus"
        if problem is not None:
            stats.frames_bad += 1
            self._limited(log_ns, "bad_frame", role.name, f"{role.name}: {problem}",
                          id=frame.arbitration_id, extended=bool(frame.is_extended_id), fd=bool(frame.is_fd),
                          dlc=frame.dlc, data=bytes(frame.data[:64]).hex())
            return
        key = (frame.arbitration_id, frame.is_extended_id)
        data = bytes(frame.data)
        if frame.is_error_frame:
            for fn in self._s_frame:
                fn(log_ns, "rx", frame, role.name, "")
            stats.error_frames += 1
            self._event(log_ns, "error_frame", f"{role.name}: error frame 0x{frame.arbitration_id:X}", role=role.name)
            return
        recent = self._recent.get(key)
        if recent is not None and data in recent:
            stats.frames_in_local += 1  # sent by a role of this process: given to the sinks at TX
        else:
            known = self._known.get(key)
            name = "" if known is None else str(known.name)
            for fn in self._s_frame:
                fn(log_ns, "rx", frame, role.name, name)
            if key in role.own_ids or recent is not None:
                # someone else on the bus sends on an id this process sends: exactly what a test
                # engineer must see (two ECUs on one id, a spoofer), never taken as data
                stats.frames_conflict += 1
                self._limited(log_ns, "id_conflict", f"{role.name}/{name}",
                              f'{role.name}: frame 0x{frame.arbitration_id:X} ("{name}") from another sender '
                              f"on an id this process sends", role=role.name, message=name)
                if key in role.own_ids:
                    return
        rx = role.rx.get(key)
        if rx is None:
            if key in self._known:
                stats.frames_ignored += 1  # in the DBC, but no node of this role reads it
            else:
                stats.frames_unknown += 1
            return
        values = rx.values
        t_rx = t_rel if self._stamp_epoch_ns is None else self._rx_time(frame, t_rel)
        bad: str | None = None
        kind = ""
        e2e = rx.e2e
        status = E2EStatus.OK
        if e2e is not None:
            status = e2e.check(data)
            code = status._value_
            e2e_counts[status._name_] += 1
            values["$e2e"] = _E2E_CODES[code]
            if not _E2E_USED[code]:
                bad, kind = f"E2E {status.name}", status.name
        content_bad = False
        if bad is None:
            try:
                decoded = rx.msg.decode(data)
            except CodecError as exc:
                stats.decode_errors += 1
                bad, kind = f"decode: {exc}", "DECODE"
            else:
                out = rx.range_check(decoded)
                if out is not None:
                    stats.range_errors += 1
                    lo, hi = rx.ranges[out]
                    bad = (f'Expected signal "{out}" value from {lo:g} to {hi:g} in message "{rx.msg.name}", '
                           f"but got {decoded[out]:g}")
                    kind = "RANGE"
            content_bad = bad is not None
        if bad is not None and t_rx < rx.last_ns + rx.due_ns and values["$valid"]:
            # before the next genuine frame is due: extra traffic on the id, ignored (the E2E
            # counter state as it was, nothing fed to the state machine)
            stats.frames_extra += 1
            if e2e is not None:
                e2e.undo()
            self._limited(log_ns, "extra_frame", f"{role.name}/{rx.msg.name}",
                          f'{role.name}: message "{rx.msg.name}": ignored a frame between its cycles ({bad})', role=role.name, message=rx.msg.name)
            return
        # a frame that came when due, good or bad, is a reception (no timeout): as AUTOSAR COM's
        # deadline monitoring and the E2E check tell a silent sender from a faulty one
        if bad is not None and not rx.observed:
            self._rx_error(log_ns, role, rx, kind, bad)
        rx.received(t_rx)
        if rx.nnd_due_ns < role.timeouts_after_ns:
            role.timeouts_after_ns = rx.nnd_due_ns
        if rx.timed_out:
            self._timeout_ended(role, rx, log_ns)
        sm = rx.sm
        if sm is not None:
            if _E2E_USED[status._value_]:
                rx.content_ok = not content_bad
            state = sm.state
            if sm.check(status) is not state:
                self._e2e_state(log_ns, role, rx, state)
            valid = sm.state is E2EState.VALID and rx.content_ok
        else:
            valid = bad is None
        if bad is None:
            values.update(decoded)
            if not rx.local:
                for fsig in self._s_signals:
                    fsig(log_ns, rx.msg.name, decoded)
        self._set_valid(log_ns, role, rx, valid, bad)

    def _set_valid(self, log_ns: int, role: _Role, rx: _Rx, valid: bool, reason: str | None) -> None:
        """The message's ``$valid``; its end is an ``invalid`` event with the reason."""
        values = rx.values
        if values["$valid"] and not valid and not rx.observed:
            text = reason or f"E2E state {rx.sm.state.name if rx.sm is not None else '?'}"
            self._event(log_ns, "invalid", f'{role.name}: message "{rx.msg.name}" invalid: {text}',
                        role=role.name, message=rx.msg.name, reason=text)
        values["$valid"] = 1.0 if valid else 0.0

    def _e2e_state(self, log_ns: int, role: _Role, rx: _Rx, before: E2EState) -> None:
        """The E2E state machine of ``rx`` left ``before``: an ``e2e_state`` event with the window's
        counts and the statuses received so far."""
        sm, e2e = rx.sm, rx.e2e
        assert sm is not None and e2e is not None
        if rx.observed:
            return
        counts = {s.name: n for s, n in e2e.counts.items() if n}
        self._event(log_ns, "e2e_state",
                    f'{role.name}: message "{rx.msg.name}" E2E {before.name} -> {sm.state.name} (window: '
                    f"{sm.ok_count} OK, {sm.error_count} errors of {sm.settings.window_size}; statuses so far: "
                    + ", ".join(f"{k} {v}" for k, v in counts.items()) + ")",
                    role=role.name, message=rx.msg.name, state=sm.state.name, previous=before.name,
                    ok_count=sm.ok_count, error_count=sm.error_count, statuses=counts)

    def _no_new_data(self, log_ns: int, role: _Role, rx: _Rx, t_rel: int) -> None:
        """Cycles of the sender passed without a frame: NO_NEW_DATA to the check and the state
        machine, once per cycle (AUTOSAR calls both once per receive cycle)."""
        sm, e2e = rx.sm, rx.e2e
        assert sm is not None and e2e is not None
        while t_rel > rx.nnd_due_ns and rx.nnd_left > 0:
            e2e.check(None)
            state = sm.state
            if sm.check(E2EStatus.NO_NEW_DATA) is not state:
                self._e2e_state(log_ns, role, rx, state)
                self._set_valid(log_ns, role, rx, sm.state is E2EState.VALID and rx.content_ok and not rx.timed_out,
                                f"no frame for {(t_rel - rx.last_ns) / 1e6:g} ms")
            rx.nnd_due_ns += rx.cycle_ns
            rx.nnd_left -= 1
        if rx.nnd_left <= 0:
            rx.nnd_due_ns = _NEVER

    def _rx_error(self, log_ns: int, role: _Role, rx: _Rx, kind: str, text: str) -> None:
        """A frame of ``rx`` failed a check when due: the first of each kind is logged (an ECU wrong
        from its very first frame shows), then the next nine and every 1000th, with the count."""
        key = f"{role.name}/{rx.msg.name}/{kind}"
        self._limited(log_ns, "rx_error", key, f'{role.name}: message "{rx.msg.name}": {text}',
                      role=role.name, message=rx.msg.name, error=kind)

    def _fd_dropped(self, role: _Role, log_ns: int, stats: RunStats) -> None:
        """CAN FD frames the classic bus dropped below the loop: counted as bad frames, logged."""
        n = role.bus.fd_frames_dropped - role.fd_dropped
        role.fd_dropped = role.bus.fd_frames_dropped
        stats.frames_in += n
        stats.frames_bad += n
        self._limited(log_ns, "bad_frame", f"{role.name}/fd", f"{role.name}: {n} CAN FD frame(s) on a classic CAN bus", role=role.name)

    def _feed(self, feed: Feed, t_rel: int, log_ns: int, stats: RunStats) -> None:
        failed = feed.failed
        try:
            stats.frames_replayed += feed.send_until(t_rel)
        except RigError:
            raise
        except Exception as exc:
            raise RunError(f"{self.config.path}: {feed.name} failed at t={t_rel / 1e9:.6f} s: "
                           f"{type(exc).__name__}: {exc}") from exc
        if feed.failed != failed:
            stats.send_errors += feed.failed - failed
            self._limited(log_ns, "send_error", feed.name, f"{feed.name}: {feed.last_error}",
                          role=feed.name)

    def _send_failed(self, role: _Role, message: str, exc: BusError, log_ns: int, stats: RunStats) -> None:
        """The bus refused a frame (TX buffer full, bus off, no ACK): counted and logged; the run goes on."""
        stats.send_errors += 1
        self._limited(log_ns, "send_error", f"{role.name}/{message}", str(exc),
                      role=role.name, message=message)

    def _timeout_ended(self, role: _Role, rx: _Rx, log_ns: int) -> None:
        """A timed-out message arrived again: its RX timeout is armed again."""
        if not rx.observed:
            self._event(log_ns, "timeout_end", f'{role.name}: message "{rx.msg.name}" received again',
                        role=role.name, message=rx.msg.name)
        role.timeouts_after_ns = -1
        rx.timed_out = False
        rx.values["$timeout"] = 0.0

    def _limited(self, log_ns: int, kind: str, key: str, text: str, **fields: Any) -> None:
        """An event of a kind that can come in floods: the first 10 per key, then every 1000th."""
        n = self._event_counts.get((kind, key), 0) + 1
        self._event_counts[(kind, key)] = n
        if n <= 10 or n % 1000 == 0:
            self._event(log_ns, kind, text + (f" ({n} so far)" if n > 10 else ""), count=n, **fields)

    def _send(self, role: _Role, bus: RigBus, msg: CompiledMessage, data: bytes, t_rel: int, log_ns: int,
              stats: RunStats, decoded: Mapping[str, Any] | None) -> None:
        frame = can.Message(arbitration_id=msg.frame_id, is_extended_id=msg.is_extended_frame, data=data,
                            is_fd=msg.is_fd, timestamp=t_rel / 1e9)
        name = str(msg.name)
        try:
            bus.send(frame)
        except BusError as exc:
            self._send_failed(role, name, exc, log_ns, stats)
            return
        recent = self._recent.get((msg.frame_id, msg.is_extended_frame))
        if recent is not None:
            recent.append(data)
        stats.frames_out += 1
        for fn in self._s_frame:
            fn(log_ns, "tx", frame, role.name, name)
        if decoded is not None:
            for fs in self._s_signals:
                fs(log_ns, name, decoded)

    def _transmit(self, role: _Role, tx: _Tx, t_rel: int, log_ns: int, stats: RunStats) -> None:
        msg = tx.msg
        try:
            data = tx.e2e.encode(tx.values) if tx.e2e is not None else msg.encode(tx.values)
        except CodecError as exc:
            raise RunError(f"{self.config.path}: role {role.name}: {exc}") from exc
        tx.sent.last = data
        # the hot path: _send inlined
        frame = can.Message(arbitration_id=msg.frame_id, is_extended_id=msg.is_extended_frame, data=data,
                            is_fd=msg.is_fd, timestamp=t_rel / 1e9)
        try:
            role.bus.send(frame)
        except BusError as exc:
            self._send_failed(role, tx.name, exc, log_ns, stats)
            return
        tx.recent.append(data)
        stats.frames_out += 1
        if self._s_frame:
            name = tx.name
            for fn in self._s_frame:
                fn(log_ns, "tx", frame, role.name, name)
            decoded = msg.decode(data)
            for fs in self._s_signals:
                fs(log_ns, name, decoded)

    def _transmit_faulty(self, role: _Role, tx: _Tx, t_rel: int, log_ns: int, stats: RunStats) -> None:
        active = self._active(tx.faults, t_rel, log_ns)
        if not active:
            self._transmit(role, tx, t_rel, log_ns, stats)
            return
        if any(h.fault.SILENT for h in active):
            return  # the sender does not send: nothing encoded, the counter stops
        msg = tx.msg
        values = apply_values(active, tx.values, tx.ranges, t_rel)
        e2e = tx.e2e
        try:
            if e2e is not None:
                sent_counter, next_counter = apply_counter(active, e2e.counter, e2e.spec.counter_max + 1)
                e2e.counter = sent_counter
                data = e2e.encode(values)
                e2e.counter = next_counter
            else:
                data = msg.encode(values)
        except CodecError as exc:
            raise RunError(f"{self.config.path}: role {role.name}: {exc}") from exc
        frames = apply_frames(active, data, e2e.spec.crc_byte if e2e is not None else None)
        for delay, payload in frames:
            decoded = msg.decode(payload) if payload == data else None
            if delay:
                self._hold(t_rel + delay, role, role.bus, msg, payload, decoded)
                continue
            if decoded is not None:
                tx.sent.last = payload
            self._send(role, role.bus, msg, payload, t_rel, log_ns, stats, decoded)

    def _hold(self, due_ns: int, role: _Role, bus: RigBus, msg: CompiledMessage, data: bytes,
              decoded: Mapping[str, Any] | None) -> None:
        self._delayed_seq += 1
        frame = can.Message(arbitration_id=msg.frame_id, is_extended_id=msg.is_extended_frame, data=data,
                            is_fd=msg.is_fd)
        heapq.heappush(self._delayed, _Delayed(due_ns, self._delayed_seq, role, bus, frame, str(msg.name), decoded))

    def _send_delayed(self, t_rel: int, log_ns: int, stats: RunStats) -> None:
        while self._delayed and self._delayed[0].due_ns <= t_rel:
            d = heapq.heappop(self._delayed)
            msg = self.messages[d.message]
            if d.role.gateway is not None:
                d.frame.timestamp = t_rel / 1e9
                try:
                    d.bus.send(d.frame)
                except BusError as exc:
                    self._send_failed(d.role, d.message, exc, log_ns, stats)
                    continue
                stats.frames_forwarded += 1
                continue
            self._send(d.role, d.bus, msg, bytes(d.frame.data), t_rel, log_ns, stats, d.decoded)

    # ------------------------------------------------------------------ gateway
    def _forward(self, role: _Role, t_rel: int, log_ns: int, stats: RunStats) -> None:
        a, b = role.bus, role.gateway
        assert b is not None
        for src, dst in ((a, b), (b, a)):
            try:
                frames = src.drain(self.rx_frames_per_cycle)
            except BusError as exc:
                stats.frames_bad += 1
                self._limited(log_ns, "bus_error", role.name, str(exc), role=role.name)
                continue
            for frame in frames:
                problem = _frame_problem(frame)
                if problem is not None:  # not forwarded: counted and logged as what it is
                    stats.frames_in += 1
                    stats.frames_bad += 1
                    self._limited(log_ns, "bad_frame", role.name, f"{role.name}: {problem}",
                                  id=frame.arbitration_id, data=bytes(frame.data[:64]).hex())
                    continue
                key = (frame.arbitration_id, frame.is_extended_id)
                if key not in self._local_tx_ids and self._s_frame:
                    known = self._known.get(key)
                    name = "" if frame.is_error_frame or known is None else str(known.name)
                    for fn in self._s_frame:
                        fn(log_ns, "rx", frame, role.name, name)
                handles = role.gw_faults.get(key)
                active = self._active(handles, t_rel, log_ns) if handles else None
                if not active or frame.is_error_frame:
                    try:
                        dst.send(frame)
                    except BusError as exc:
                        self._send_failed(role, str(key), exc, log_ns, stats)
                        continue
                    stats.frames_forwarded += 1
                    continue
                self._forward_faulty(role, dst, frame, active, t_rel, stats)

    def _forward_faulty(self, role: _Role, dst: RigBus, frame: can.Message, active: list[FaultHandle],
                        t_rel: int, stats: RunStats) -> None:
        if any(h.fault.SILENT for h in active):
            return
        msg = self._known[(frame.arbitration_id, frame.is_extended_id)]
        data = bytes(frame.data)
        spec = self._e2e_spec(msg)
        if any(h.fault.SIGNAL or h.fault.COUNTER for h in active):
            try:  # rewrite the payload and protect it again: a spoofed value with a valid CRC
                values: dict[str, Any] = dict(msg.decode(data))
                ranges = {s: signal_range(self.plan.db_messages[msg.name], s) for s in values}
                values = apply_values(active, values, ranges, t_rel)
                if spec is not None:
                    key = (frame.arbitration_id, frame.is_extended_id)
                    if any(h.fault.COUNTER for h in active):
                        # the sender counts on regardless: carry the fault's counter offset from frame
                        # to frame, so the receiver sees what a faulty sender would have sent
                        modulo = spec.counter_max + 1
                        natural = int(values[spec.counter_signal])
                        sent, nxt = apply_counter(active, natural + role.gw_shift.get(key, 0), modulo)
                        role.gw_shift[key] = (nxt - natural - 1) % modulo
                        values[spec.counter_signal] = sent
                    else:
                        role.gw_shift.pop(key, None)
                    raw = msg.encode(values)
                    k = spec.crc_byte
                    data = raw[:k] + bytes((spec.crc_function(msg.length)(raw),)) + raw[k + 1:]
                else:
                    data = msg.encode(values)
            except CodecError:
                pass  # a frame from outside that does not decode is forwarded as it came
        for delay, payload in apply_frames(active, data, spec.crc_byte if spec is not None else None):
            out = can.Message(arbitration_id=frame.arbitration_id, is_extended_id=frame.is_extended_id,
                              data=payload, is_fd=frame.is_fd, bitrate_switch=frame.bitrate_switch,
                              timestamp=t_rel / 1e9)
            if delay:
                self._delayed_seq += 1
                heapq.heappush(self._delayed, _Delayed(t_rel + delay, self._delayed_seq, role, dst, out,
                                                       str(msg.name), None))
                continue
            try:
                dst.send(out)
            except BusError as exc:
                self._send_failed(role, str(msg.name), exc, self._log_ns, stats)
                continue
            stats.frames_forwarded += 1

    def _e2e_spec(self, msg: CompiledMessage) -> E2ESpec | None:
        name = str(msg.name)
        if name not in self._e2e_specs:
            from rig.e2e import e2e_spec

            self._e2e_specs[name] = e2e_spec(msg, self.plan.db_messages[name])
        return self._e2e_specs[name]

    # ------------------------------------------------------------------ close
    def close(self) -> None:
        """End the run in the sinks (final statistics, why it ended), close sinks, models, buses."""
        if self._closed:
            return
        self._closed = True
        errors: list[BaseException] = []
        stats = self.stats
        if self.sinks and not self._ended and hasattr(self, "_s_event"):
            self._ended = True
            summary = stats.summary()
            end_ns = self._epoch0 + stats.sim_time_ns
            for s in self.sinks:
                try:
                    s.end(end_ns, summary)
                except Exception as exc:
                    errors.append(exc)
        for s in self.sinks:
            try:
                s.close()
            except Exception as exc:
                errors.append(exc)
        if self._realtime is not None:
            try:
                self._realtime.close()
            except Exception as exc:
                errors.append(exc)
        for model in self._models.values():
            try:
                model.close()
            except Exception as exc:
                errors.append(exc)
        for feed in self._feeds:
            try:
                feed.close()
            except Exception as exc:
                errors.append(exc)
        for role in self._roles:
            for bus in (role.bus, role.gateway):
                if bus is None:
                    continue
                try:
                    bus.close()
                except Exception as exc:
                    errors.append(exc)
        if errors:
            raise RunError(f"{self.config.path}: closing failed: {errors[0]}") from errors[0]

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self.close()


class _Sent(Mapping[str, Any]):
    """A TX message as a receiver would see it: the last sent frame, decoded on first look."""

    __slots__ = ("_data", "_msg", "_values", "last")

    def __init__(self, msg: CompiledMessage, initial: Mapping[str, Any]) -> None:
        self._msg = msg
        self._values: dict[str, Any] = {**initial, "$valid": 0.0, "$timeout": 0.0,
                                        "$e2e": E2E_CODE[E2EStatus.INITIAL]}
        self._data: bytes | None = None
        self.last: bytes | None = None

    def _current(self) -> dict[str, Any]:
        if self.last is not self._data:
            self._data = self.last
            if self.last is not None:
                self._values.update(self._msg.decode(self.last))
                self._values["$valid"] = 1.0
                self._values["$e2e"] = E2E_CODE[E2EStatus.OK]
        return self._values

    def __getitem__(self, key: str) -> Any:
        return self._current()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._current())

    def __len__(self) -> int:
        return len(self._values)


class _ReadOnly(Mapping[str, float]):
    """A live read-only window on a model's port dict."""

    __slots__ = ("_d",)

    def __init__(self, d: dict[str, float]) -> None:
        self._d = d

    def __getitem__(self, key: str) -> float:
        return self._d[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)
