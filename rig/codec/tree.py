"""The signal tree: what the codec knows of one message, computed once at compile time.

:func:`_make_sig` turns each cantools :class:`~cantools.database.can.Signal` into a
:class:`_Sig` (positions in the little and big message integers, struct codes for
byte-aligned fields, conversion, range limits); :func:`_build_tree` groups them into
:class:`_Node` s exactly as cantools' ``Message._create_codec`` does (one node per
multiplexer id, shared when two ids select the same signals) and :func:`_check_node`
refuses what cantools itself would pack wrongly. Both the reference path
(:mod:`rig.codec.reference`) and the code generator (:mod:`rig.codec.generator`) work
on this tree. Also the value types of the public API.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from cantools.database.can import Message, Signal
from cantools.database.conversion import (
    BaseConversion,
    IdentityConversion,
    LinearConversion,
    LinearIntegerConversion,
    NamedSignalConversion,
)
from cantools.database.namedsignalvalue import NamedSignalValue

from rig.errors import CodecError

#: A physical (or, with ``scaling=False``, raw) value accepted by ``encode``.
SignalValue = float | int | str
#: A value ``decode`` may return: ``NamedSignalValue`` only with ``decode_choices=True``.
DecodedValue = float | int | str | NamedSignalValue
#: A frame ``decode`` accepts.
Data = bytes | bytearray | memoryview

# struct codes and packers of byte-aligned integer and IEEE float signals, by bit length
_STRUCT_INT = {8: "B", 16: "H", 32: "I", 64: "Q"}
_STRUCT_FLOAT = {16: "e", 32: "f", 64: "d"}
_FLOAT_PACK = {n: struct.Struct("<" + c).pack for n, c in _STRUCT_FLOAT.items()}
_FLOAT_UNPACK = {n: struct.Struct("<" + c).unpack for n, c in _STRUCT_FLOAT.items()}


@dataclass(eq=False)
class _Sig:
    """Everything the generator and the reference path need about one signal, precomputed."""

    idx: int
    signal: Signal
    name: str
    length: int
    little: bool
    pos: int  # LSB position in the little (Intel) or big (Motorola) message integer
    end_bit: int  # cantools' sequential start bit + length (truncation rule)
    bitmask_l: int  # the signal's bits in little-integer coordinates (overlap check)
    signed: bool
    is_float: bool
    conv: BaseConversion
    base: BaseConversion  # the numeric conversion (NamedSignalConversion's inner one)
    choices: Mapping[int, Any] | None
    inv: Mapping[str, int] | None
    minimum: float | None
    maximum: float | None
    lo: float | None  # minimum - abs(scale) * 1e-6, as cantools compares
    hi: float | None
    aligned: tuple[str, int, str] | None  # (struct code, byte offset, "<" or ">")
    sub_byte: tuple[int, int] | None  # (byte index, shift) when inside one byte

    @property
    def mask(self) -> int:
        return (1 << self.length) - 1

    @property
    def half(self) -> int:
        return 1 << (self.length - 1)

    @property
    def raw_min(self) -> int:
        return -self.half if self.signed else 0

    @property
    def raw_max(self) -> int:
        return self.half - 1 if self.signed else self.mask

    @property
    def kind(self) -> str:
        base = self.base
        if type(base) is IdentityConversion:
            return "identity"
        if type(base) is LinearIntegerConversion:
            return "linint"
        if type(base) is LinearConversion:
            return "linear"
        return "other"


@dataclass(eq=False)
class _Node:
    """One cantools codec node: its signals and, per multiplexer, the child nodes."""

    key: tuple[str, ...]
    signals: list[_Sig]
    muxes: dict[str, dict[int, _Node]] = field(default_factory=dict)


def _network_start(signal: Signal) -> int:
    """cantools' ``start_bit()``: Motorola start bit in network (MSB first) order."""
    if signal.byte_order == "big_endian":
        return 8 * (signal.start // 8) + (7 - (signal.start % 8))
    return int(signal.start)


def _make_sig(message: Message, idx: int, signal: Signal) -> _Sig:
    name = message.name
    length = int(signal.length)
    total = 8 * message.length
    little = signal.byte_order == "little_endian"
    conv = signal.conversion
    base = conv._conversion if isinstance(conv, NamedSignalConversion) else conv
    if length <= 0:
        raise CodecError(
            f'Signal "{signal.name}" of message "{name}" has length {length}; expected > 0.'
        )
    if little:
        start = int(signal.start)
        pos = start
        end_bit = start + length
        bitmask_l = ((1 << length) - 1) << start
    else:
        sb = _network_start(signal)
        pos = total - sb - length
        end_bit = sb + length
        bitmask_l = 0
        for k in range(sb, sb + length):
            bitmask_l |= 1 << (8 * (k // 8) + 7 - k % 8)
    if pos < 0 or end_bit > total or (little and signal.start < 0):
        raise CodecError(
            f'Signal "{signal.name}" (start bit {signal.start}, {length} bits, {signal.byte_order}) '
            f'does not fit in the {message.length} bytes of message "{name}".'
        )
    is_float = bool(conv.is_float)
    if is_float and length not in _STRUCT_FLOAT:
        raise CodecError(
            f'Float signal "{signal.name}" of message "{name}" has {length} bits; expected 16, 32 or 64.'
        )
    aligned: tuple[str, int, str] | None = None
    first = pos if little else end_bit - length  # sequential first bit
    if first % 8 == 0:
        code = _STRUCT_FLOAT.get(length) if is_float else _STRUCT_INT.get(length)
        if code is not None:
            if signal.is_signed and not is_float:
                code = code.lower()
            aligned = (code, first // 8, "<" if little else ">")
    sub_byte: tuple[int, int] | None = None
    if not is_float and length < 8:
        if little and pos // 8 == (pos + length - 1) // 8:
            sub_byte = (pos // 8, pos % 8)
        elif not little and first // 8 == (first + length - 1) // 8:
            sub_byte = (first // 8, 8 - first % 8 - length)
    scale = conv.scale
    minimum = signal.minimum
    maximum = signal.maximum
    lo = None if minimum is None else minimum - abs(scale) * 1e-6
    hi = None if maximum is None else maximum + abs(scale) * 1e-6
    choices = conv.choices if conv.choices else None
    inv: Mapping[str, int] | None = None
    if isinstance(conv, NamedSignalConversion):
        inv = conv._inverse_choices
    return _Sig(
        idx=idx,
        signal=signal,
        name=signal.name,
        length=length,
        little=little,
        pos=pos,
        end_bit=end_bit,
        bitmask_l=bitmask_l,
        signed=bool(signal.is_signed),
        is_float=is_float,
        conv=conv,
        base=base,
        choices=choices,
        inv=inv,
        minimum=minimum,
        maximum=maximum,
        lo=lo,
        hi=hi,
        aligned=aligned,
        sub_byte=sub_byte,
    )


def _build_tree(message: Message, sigs: dict[str, _Sig]) -> _Node:
    """The codec tree exactly as cantools' ``Message._create_codec`` builds it."""
    by_parent: dict[str | None, list[tuple[Signal, set[int] | None]]] = {}
    for s in message.signals:
        ids = None if s.multiplexer_ids is None else set(s.multiplexer_ids)
        by_parent.setdefault(s.multiplexer_signal, []).append((s, ids))
    memo: dict[tuple[str, ...], _Node] = {}

    def build(parent: str | None, mux_id: int | None) -> _Node:
        members: list[Signal] = []
        for signal, ids in by_parent.get(parent, []):
            if mux_id is not None and (ids is None or mux_id not in ids):
                continue
            members.append(signal)
        key = (str(parent), *(s.name for s in members))
        node = memo.get(key)
        if node is not None:
            return node
        node = _Node(key=key, signals=[sigs[s.name] for s in members])
        memo[key] = node
        for signal in members:
            if not signal.is_multiplexer:
                continue
            children: set[int] = set()
            for child, _ in by_parent.get(signal.name, []):
                if child.multiplexer_ids is not None:
                    children.update(child.multiplexer_ids)
            if signal.conversion.choices:
                children.update(signal.conversion.choices.keys())
            if children:
                node.muxes[signal.name] = {cid: build(signal.name, cid) for cid in sorted(children)}
        return node

    return build(None, None)


def _check_node(message: Message, node: _Node, seen: set[int]) -> None:
    """Refuse what cantools' bitstruct formats would pack wrongly (see :mod:`rig.codec`)."""
    if id(node) in seen:
        return
    seen.add(id(node))
    used = 0
    owner: dict[int, str] = {}
    end = -1
    for s in node.signals:
        if used & s.bitmask_l:
            other = next(n for b, n in owner.items() if b & s.bitmask_l)
            raise CodecError(
                f'Signals "{s.name}" and "{other}" overlap in message "{message.name}".'
            )
        used |= s.bitmask_l
        owner[s.bitmask_l] = s.name
        if s.little:
            if s.pos < end:
                raise CodecError(
                    f'Signal "{s.name}" of message "{message.name}" is not sorted by start bit '
                    f"(start {s.pos} < {end}); cantools packs such a message wrongly, load the DBC "
                    "with the default signal sorting."
                )
            end = s.pos + s.length
    for children in node.muxes.values():
        for child in children.values():
            _check_node(message, child, seen)

