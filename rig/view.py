"""A read-only per-cycle view of a running rig: every signal as its receiver sees it, every node port.

:class:`rig.loop.Rig` builds one :class:`RigView` and updates only its time each cycle; the values
are the loop's own stores seen through read-only mappings, so looking costs nothing when nobody
looks. Keys:

- ``"Message.Signal"``: the physical value as decoded by the role that receives the message (so
  quantised by the DBC), or, for a message only sent here, as decoded from the sent frame;
- ``"Message.$valid"`` / ``"Message.$timeout"`` / ``"Message.$e2e"``: its reception status (1/0,
  and the E2E status code of :data:`rig.loop.E2E_CODE`); a message only sent here is valid once sent;
- ``"node.port"``: a node's output, else its input, in the port's unit.

Hooks (:meth:`rig.loop.Rig.add_hook`) get the view after the nodes stepped and before TX.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

Value = float | int | str


@dataclass(frozen=True)
class NodeView:
    """A node's ports, read-only: ``inputs`` and ``outputs`` [port units]; ``states()`` as logged."""

    name: str
    inputs: Mapping[str, float]
    outputs: Mapping[str, float]
    states: Callable[[], dict[str, float]]


class RigView:
    """The rig at the current cycle: ``cycle``, ``t_ns`` (schedule time), signals and node ports."""

    __slots__ = ("_messages", "_nodes", "cycle", "period_ns", "t_ns")

    def __init__(self, messages: Mapping[str, Mapping[str, Any]], nodes: Mapping[str, NodeView], period_ns: int) -> None:
        self._messages = {name: MappingProxyType(values) for name, values in messages.items()}
        self._nodes = dict(nodes)
        self.period_ns = period_ns
        self.cycle = 0
        self.t_ns = 0

    @property
    def t_s(self) -> float:
        """Schedule time of the cycle [s]."""
        return self.t_ns / 1e9

    @property
    def messages(self) -> list[str]:
        return list(self._messages)

    @property
    def nodes(self) -> list[str]:
        return list(self._nodes)

    def message(self, name: str) -> Mapping[str, Value]:
        """Every signal (and status) of ``name``, read-only and live."""
        try:
            return self._messages[name]
        except KeyError:
            raise KeyError(f'unknown message "{name}" in this run (known: {", ".join(self._messages)})') from None

    def node(self, name: str) -> NodeView:
        try:
            return self._nodes[name]
        except KeyError:
            raise KeyError(f'unknown node "{name}" in this run (known: {", ".join(self._nodes)})') from None

    def ref(self, key: str) -> Callable[[], Value]:
        """A function returning ``key``'s current value: resolved once, cheap to call every cycle."""
        owner, _, name = key.partition(".")
        if not name:
            raise KeyError(f'"{key}" is not "Message.Signal" or "node.port"')
        values = self._messages.get(owner)
        if values is not None:
            if name not in values:
                raise KeyError(f'unknown signal "{name}" in message "{owner}" (signals: {", ".join(values)})')
            return lambda: values[name]
        node = self._nodes.get(owner)
        if node is not None:
            for ports in (node.outputs, node.inputs):
                if name in ports:
                    return lambda ports=ports: ports[name]  # type: ignore[misc]
            raise KeyError(f'node "{owner}" has no port "{name}" (ports: {", ".join([*node.outputs, *node.inputs])})')
        raise KeyError(f'"{key}": no message or node "{owner}" in this run')

    def __getitem__(self, key: str) -> Value:
        return self.ref(key)()

    def get(self, key: str, default: Value | None = None) -> Value | None:
        try:
            return self[key]
        except KeyError:
            return default

    def keys(self) -> Iterator[str]:
        """Every key: ``Message.Signal`` (with statuses), then ``node.port``."""
        for m, values in self._messages.items():
            for s in values:
                yield f"{m}.{s}"
        for n, node in self._nodes.items():
            for p in (*node.outputs, *node.inputs):
                yield f"{n}.{p}"

    def __contains__(self, key: object) -> bool:
        if not isinstance(key, str):
            return False
        try:
            self.ref(key)
        except KeyError:
            return False
        return True
