"""``local``: a lean in-process CAN bus for software-in-the-loop runs.

python-can's ``virtual`` interface deep-copies every frame for every receiver and goes through a
locked queue (about 10 us a send here). The rig's own roles never modify a frame after sending
it, so ``local`` hands the same immutable :class:`can.Message` to every other bus on the channel
through a ``deque``: about 1 us a send. Filters are applied on delivery, so frames a role does not
read never reach its queue (``rig.bus`` lists ``local`` among the interfaces that filter below Python,
and its ``_recv_internal`` reports frames as filtered, as python-can's interface contract asks).

It is registered with python-can under the ``can.interface`` entry point name ``local``, so
``can.Bus(interface="local", channel="demo")`` and the spec ``local:demo`` both work. Like
``virtual`` it is single-process; unlike ``virtual`` the receivers must treat frames as read-only.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Sequence
from typing import Any

import can
from can.typechecking import CanFilters

_channels: dict[Any, list[LocalBus]] = {}
_lock = threading.Lock()


class LocalBus(can.BusABC):  # type: ignore[misc]
    """In-process bus; buses opened on the same channel see each other's frames."""

    def __init__(self, channel: Any = "local", can_filters: CanFilters | None = None,
                 receive_own_messages: bool = False, fd: bool = True, **kwargs: Any) -> None:
        self._queue: deque[can.Message] = deque()
        self._exact: set[tuple[int, bool]] | None = None
        self._receive_own = receive_own_messages
        self.channel_info = f"rig local bus {channel!r}"
        self._channel = channel
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)
        self._is_filtered = True
        self._can_protocol = can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20
        with _lock:
            self._peers = _channels.setdefault(channel, [])
            self._peers.append(self)

    # filters: exact-id filters (what rig.bus.filters_for builds) become a set look-up
    def _apply_filters(self, filters: CanFilters | None) -> None:
        self._filters = filters
        self._exact = None
        if filters:
            exact: set[tuple[int, bool]] = set()
            for f in filters:
                ext = bool(f.get("extended", False))
                full = 0x1FFFFFFF if ext else 0x7FF
                if (f["can_mask"] & full) != full:
                    exact = set()
                    break
                exact.add((f["can_id"] & full, ext))
            else:
                self._exact = exact

    def _wants(self, msg: can.Message) -> bool:
        exact = self._exact
        if exact is not None:
            return (msg.arbitration_id, msg.is_extended_id) in exact
        return bool(self._matches_filters(msg))

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        for peer in self._peers:
            if (peer is not self or self._receive_own) and peer._wants(msg):
                peer._queue.append(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        try:
            return self._queue.popleft(), True
        except IndexError:
            return None, True

    def drain_queued(self, max_frames: int) -> Sequence[can.Message]:
        """Everything queued now, without per-frame calls (used by :meth:`rig.bus.RigBus.drain`)."""
        q = self._queue
        if len(q) <= max_frames:
            frames = list(q)
            q.clear()
            return frames
        return [q.popleft() for _ in range(max_frames)]

    def shutdown(self) -> None:
        with _lock:
            peers = _channels.get(self._channel)
            if peers is not None and self in peers:
                peers.remove(self)
                if not peers:
                    del _channels[self._channel]
        super().shutdown()
