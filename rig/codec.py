"""Generated fast codec for DBC messages, bit-identical to cantools.

``compile_message`` turns one cantools :class:`~cantools.database.can.Message`
into a :class:`CompiledMessage` whose ``encode``/``decode`` are Python
functions *generated from the message definition*: source text is built per
message (constants inlined, one branch per multiplexer id) and ``exec``-ed.
``CompiledMessage.source`` holds that text for debugging.

How it is fast
--------------
* decode: byte-aligned 8/16/32/64-bit fields (and bytes that hold sub-byte
  signals) come out of one ``struct.Struct.unpack`` call, which also checks the
  frame length; other fields are shifted and masked out of
  ``int.from_bytes(data, "little")`` (Intel) or ``int.from_bytes(data, "big")``
  (Motorola: in the big-endian integer every Motorola signal is contiguous),
  neighbours grouped into < 2**30 windows so that most operations are on
  single-digit ints; small signals with choices, sign extension or a float
  scale (up to 8/8/12 bits) are decoded through a precomputed tuple; the
  result is one dict display. The dict itself (~150 ns for 5 keys) is the
  largest single cost left.
* encode: the values are looked up, converted to raw exactly as cantools does
  (``round((value - offset) / scale)``, the ``divmod`` path of
  ``LinearIntegerConversion`` for signals longer than 52 bits), range-checked
  with inlined comparisons on the physical value, and packed with one
  ``struct.pack`` call or by or-ing shifted raws into one integer and
  ``int.to_bytes``. A raw range check is emitted only where the strict range
  check cannot already guarantee it.

Anything the fast path does not expect (a missing or extra signal, a value out
of range, a ``NamedSignalValue``, a float32 overflow, NaN ...) makes it fall
back to a reference implementation that follows cantools step by step and
either produces the same bytes as cantools or raises a one-line
:class:`~rig.errors.EncodeError`. Decoding a frame shorter than the message
raises :class:`~rig.errors.DecodeError` (or, with ``allow_truncated``, decodes
the signals that are complete, as cantools does).

Semantics (cantools 45, ``Message.encode(..., strict=True)`` /
``Message.decode(...)``): same bytes, same decoded values and types (int for
identity and integer scale/offset conversions, float otherwise, IEEE for float
signals); with ``decode_choices=True`` the same ``NamedSignalValue`` objects
cantools returns; multiplexed messages (nested and extended multiplexing)
encode and decode. Range errors carry cantools' text verbatim (``Expected
signal "X" value greater than or equal to 0 in message "M", but got -1.``, and
cantools' "smaller than or equal to" for the maximum).

Intentional differences from cantools (all about errors or leniency, never
about bytes or values):

* every failure is a one-line :class:`~rig.errors.EncodeError` /
  :class:`~rig.errors.DecodeError` naming message, signal, limit and value,
  where cantools raises ``KeyError`` (unknown choice string), ``OverflowError``
  (raw does not fit, from bitstruct), ``ValueError`` (``int(nan)`` for a float
  signal with choices) or an ``EncodeError`` without text (unknown choice of a
  multiplexer selector);
* the missing-signal error lists every missing signal of the multiplexer level
  (cantools names the first one);
* ``encode`` accepts any ``Mapping`` (cantools wants a ``dict``) and, on the
  fast path, any number-like value (numpy scalars, whose own arithmetic then
  applies); cantools rejects non ``int``/``float`` numbers;
* ``decode`` defaults to ``decode_choices=False`` (cantools: ``True``); pass it
  explicitly to get choices;
* the generated ``encode``/``decode`` also accept their keyword arguments
  positionally (a keyword-only signature costs ~40 ns per call in CPython
  3.11); the declared (typed) signatures are keyword-only;
* messages cantools itself packs wrongly (signals not sorted by start bit with
  ``sort_signals=None``, overlapping signals loaded with ``strict=False``) and
  container messages are refused with a ``CodecError`` at compile time.
"""

from __future__ import annotations

import ctypes
import difflib
import math
import operator
import struct
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, cast, overload

from cantools.database.can import Database, Message, Signal
from cantools.database.conversion import (
    BaseConversion,
    IdentityConversion,
    LinearConversion,
    LinearIntegerConversion,
    NamedSignalConversion,
)
from cantools.database.namedsignalvalue import NamedSignalValue

from rig.errors import CodecError, ConfigError, DecodeError, EncodeError

__all__ = [
    "CompiledDatabase",
    "CompiledMessage",
    "DecodedValue",
    "SignalValue",
    "UnknownMessageError",
    "UnknownSignalError",
    "compile_database",
    "compile_message",
]

#: A physical (or, with ``scaling=False``, raw) value accepted by ``encode``.
SignalValue = float | int | str
#: A value ``decode`` may return: ``NamedSignalValue`` only with ``decode_choices=True``.
DecodedValue = float | int | str | NamedSignalValue
Data = bytes | bytearray | memoryview


class UnknownSignalError(EncodeError, KeyError):
    """A signal name that the message does not have (also a ``KeyError``)."""

    __str__ = Exception.__str__


class UnknownMessageError(ConfigError, KeyError):
    """A message name that the database does not have (also a ``KeyError``)."""

    __str__ = Exception.__str__


class _Miss(Exception):
    """Raised inside generated code: leave the fast path, use the reference one."""


class _EncodeFn(Protocol):
    def __call__(
        self, values: Mapping[str, Any], *, scaling: bool = True, strict: bool = True
    ) -> bytes: ...


class _DecodeFn(Protocol):
    @overload
    def __call__(
        self,
        data: Data,
        *,
        scaling: bool = True,
        decode_choices: Literal[False] = False,
        allow_truncated: bool = False,
    ) -> dict[str, float | int | str]: ...

    @overload
    def __call__(
        self,
        data: Data,
        *,
        scaling: bool = True,
        decode_choices: bool,
        allow_truncated: bool = False,
    ) -> dict[str, DecodedValue]: ...


_STRUCT_INT = {8: "B", 16: "H", 32: "I", 64: "Q"}
_STRUCT_FLOAT = {16: "e", 32: "f", 64: "d"}
_FLOAT_PACK = {n: struct.Struct("<" + c).pack for n, c in _STRUCT_FLOAT.items()}
_FLOAT_UNPACK = {n: struct.Struct("<" + c).unpack for n, c in _STRUCT_FLOAT.items()}
_SMALL_TABLE_BITS = 8  # choices / signed values decoded through a table up to this length
_SCALED_TABLE_BITS = 12  # scaled (float) values decoded through a table up to this length
_EXACT_DIVISION_BITS = 52  # up to here round((v - o) / s) equals cantools' divmod path
_MAX_LISTED = 8  # choices/names listed in an error message
_WINDOW_BITS = 30  # CPython's int digit: operations below 2**30 are single-digit


# --------------------------------------------------------------------------- plan


@dataclass(eq=False)
class _Sig:
    """Everything the generator needs about one signal, precomputed."""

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
    """Refuse what cantools' bitstruct formats would pack wrongly (see module doc)."""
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


# --------------------------------------------------------------------------- helpers


def _format_or(items: Sequence[object]) -> str:
    strings = [str(i) for i in items]
    if len(strings) <= 1:
        return "".join(strings)
    return f"{', '.join(strings[:-1])} or {strings[-1]}"


def _quoted(names: Sequence[object], limit: int = _MAX_LISTED) -> str:
    shown = [f'"{n}"' for n in names[:limit]]
    more = f" (+{len(names) - limit} more)" if len(names) > limit else ""
    return ", ".join(shown) + more


def _c_float32_bits(value: Any) -> int:
    """The bits of ``(float)value`` like bitstruct's C cast (no overflow error)."""
    try:
        return int.from_bytes(_FLOAT_PACK[32](value), "little")
    except OverflowError:
        return int.from_bytes(bytes(ctypes.c_float(value)), sys.byteorder)


def _is_zero(x: Any) -> bool:
    return type(x) in (int, float) and x == 0


def _negative_zero(x: Any) -> bool:
    return type(x) is float and x == 0 and math.copysign(1.0, x) < 0


# --------------------------------------------------------------------------- reference path


class _Reference:
    """cantools' algorithm step by step, on the same plan: errors and odd inputs."""

    def __init__(self, message: Message, root: _Node) -> None:
        self.name = message.name
        self.length = message.length
        self.root = root

    # ---- encode

    def encode(self, values: Any, scaling: bool, strict: bool) -> bytes:
        if strict and not isinstance(values, Mapping):
            raise EncodeError(
                f'Expected a mapping of signal names to values to encode message "{self.name}", '
                f"but got {type(values).__name__}."
            )
        used: list[_Sig] = []
        self._gather(self.root, values, used)
        if strict:
            names = {s.name for s in used}
            extra = [k for k in values if k not in names]
            if extra:
                raise EncodeError(
                    f'Signal(s) {_quoted(extra)} are not used to encode message "{self.name}" '
                    f"(with these multiplexer values); strict encoding refuses them."
                )
            for s in used:
                self._check(s, values[s.name], scaling)
        xl = xb = 0
        for s in used:
            value = values[s.name]
            bits = self.bits(s, self._raw(s, value, scaling), value)
            if s.little:
                xl |= bits << s.pos
            else:
                xb |= bits << s.pos
        n = self.length
        return (xl | int.from_bytes(xb.to_bytes(n, "big"), "little")).to_bytes(n, "little")

    @staticmethod
    def _get(values: Any, name: str) -> Any:
        try:
            return values[name]
        except Exception:
            return None

    def _gather(self, node: _Node, values: Any, used: list[_Sig]) -> None:
        missing = [s.name for s in node.signals if self._get(values, s.name) is None]
        if missing:
            raise EncodeError(
                f'Message "{self.name}" needs signal(s) {_quoted(missing)} for encoding, '
                "but they are missing."
            )
        used.extend(node.signals)
        for selector, children in node.muxes.items():
            sig = next(s for s in node.signals if s.name == selector)
            value = values[selector]
            number = self._mux_number(sig, value)
            child = children.get(number) if number is not None else None
            if child is None:
                raise EncodeError(
                    f'A valid value for the multiplexer selector signal "{selector}" of message '
                    f'"{self.name}" is required: expected one of {{{_format_or(list(children))}}}, '
                    f"but got {value!r}."
                )
            self._gather(child, values, used)

    def _mux_number(self, s: _Sig, value: Any) -> int | None:
        if isinstance(value, (str, NamedSignalValue)):
            try:
                return int(s.conv.choice_to_number(str(value)))
            except KeyError:
                raise self._bad_choice(s, value) from None
        try:
            return int(value)
        except (TypeError, ValueError, OverflowError):
            return None

    def _bad_choice(self, s: _Sig, value: Any) -> EncodeError:
        if not s.inv:
            return EncodeError(
                f'Invalid value "{value}" for signal "{s.name}" in message "{self.name}": '
                "the signal has no choices, expected a number."
            )
        return EncodeError(
            f'Invalid value "{value}" for signal "{s.name}" in message "{self.name}": expected a '
            f"number or one of the choices {_quoted(list(s.inv))}."
        )

    def _cannot(self, s: _Sig, value: Any, exc: BaseException | str) -> EncodeError:
        return EncodeError(
            f'Cannot encode value {value!r} of signal "{s.name}" in message "{self.name}": {exc}.'
        )

    @staticmethod
    def _number(value: Any) -> Any:
        """``value`` when cantools treats it as a number, a coerced number-like, or None."""
        if isinstance(value, (int, float)):
            return value
        if isinstance(value, (str, NamedSignalValue)) or value is None:
            return None
        if hasattr(value, "__index__"):
            return operator.index(value)
        if hasattr(value, "__float__"):
            return float(value)
        return None

    def _check(self, s: _Sig, value: Any, scaling: bool) -> None:
        """``Message._assert_signal_values_valid`` for one signal."""
        conv = s.conv
        if isinstance(value, (str, NamedSignalValue)):
            try:
                conv.choice_to_number(str(value))
            except KeyError:
                raise self._bad_choice(s, value) from None
            return
        number = self._number(value)
        if number is None:
            raise EncodeError(
                f'Unable to encode signal "{s.name}" of message "{self.name}" with type '
                f'"{type(value).__name__}".'
            )
        try:
            if scaling:
                scaled = number
                raw = conv.numeric_scaled_to_raw(number)
            else:
                scaled = conv.raw_to_scaled(number, decode_choices=False)
                raw = number
        except (TypeError, ValueError, OverflowError, ZeroDivisionError) as exc:
            raise self._cannot(s, value, exc) from None
        if conv.choices and raw in conv.choices:
            return
        if s.minimum is not None and scaled < s.minimum - abs(conv.scale) * 1e-6:
            raise EncodeError(
                f'Expected signal "{s.name}" value greater than or equal to {s.minimum} in '
                f'message "{self.name}", but got {scaled}.'
            )
        if s.maximum is not None and scaled > s.maximum + abs(conv.scale) * 1e-6:
            raise EncodeError(
                f'Expected signal "{s.name}" value smaller than or equal to {s.maximum} in '
                f'message "{self.name}", but got {scaled}.'
            )

    def _raw(self, s: _Sig, value: Any, scaling: bool) -> Any:
        """``utils._encode_signal_values`` for one signal."""
        conv = s.conv
        if isinstance(value, str):
            try:
                return conv.choice_to_number(value)
            except KeyError:
                raise self._bad_choice(s, value) from None
        if isinstance(value, NamedSignalValue):
            if value != conv.raw_to_scaled(value.value, decode_choices=True):
                raise EncodeError(
                    f"Invalid 'NamedSignalValue' name/value pair not found! Name {value.name}, "
                    f'value {value.value} (signal "{s.name}" in message "{self.name}").'
                )
            return value.value
        number = self._number(value)
        if number is None:
            raise EncodeError(
                f'Unable to encode signal "{s.name}" of message "{self.name}" with type '
                f'"{type(value).__name__}".'
            )
        try:
            if scaling:
                return conv.numeric_scaled_to_raw(number)
            return number if conv.is_float else round(number)
        except (TypeError, ValueError, OverflowError, ZeroDivisionError) as exc:
            raise self._cannot(s, value, exc) from None

    def bits(self, s: _Sig, raw: Any, value: Any) -> int:
        """The raw value as an unsigned bit pattern of ``s.length`` bits (bitstruct.c's rules)."""
        if s.is_float:
            try:
                if s.length == 32:
                    return _c_float32_bits(raw)
                return int.from_bytes(_FLOAT_PACK[s.length](raw), "little")
            except (TypeError, ValueError, OverflowError, struct.error) as exc:
                raise self._cannot(s, value, exc) from None
        try:
            raw_int = operator.index(raw)
        except TypeError as exc:
            raise self._cannot(s, value, exc) from None
        if not s.raw_min <= raw_int <= s.raw_max:
            kind = "signed" if s.signed else "unsigned"
            raise EncodeError(
                f'Expected signal "{s.name}" raw value from {s.raw_min} to {s.raw_max} '
                f'({s.length} bits {kind}) in message "{self.name}", but got {raw_int} '
                f"(value {value!r})."
            )
        return raw_int & s.mask

    # ---- decode

    def decode(
        self, data: Data, scaling: bool, decode_choices: bool, allow_truncated: bool
    ) -> dict[str, DecodedValue]:
        expected = self.length
        actual = len(data)
        raw_data = bytes(data)
        if actual != expected:
            if actual > expected:
                raw_data = raw_data[:expected]
            elif allow_truncated:
                raw_data = raw_data.ljust(expected, b"\xff")
            else:
                raise DecodeError(
                    f'Wrong data size for message "{self.name}": {actual} instead of '
                    f"{expected} bytes."
                )
        truncated_bits = 8 * actual if actual < expected else -1
        x = int.from_bytes(raw_data, "little")
        xb = int.from_bytes(raw_data, "big")
        out: dict[str, DecodedValue] = {}
        self._decode_node(self.root, x, xb, scaling, decode_choices, truncated_bits, out)
        return out

    def extract(self, s: _Sig, x: int, xb: int) -> int | float:
        bits = ((x if s.little else xb) >> s.pos) & s.mask
        if s.is_float:
            value: float = _FLOAT_UNPACK[s.length](bits.to_bytes(s.length // 8, "little"))[0]
            return value
        if s.signed and bits & s.half:
            return bits - (1 << s.length)
        return bits

    def _decode_node(
        self,
        node: _Node,
        x: int,
        xb: int,
        scaling: bool,
        decode_choices: bool,
        truncated_bits: int,
        out: dict[str, DecodedValue],
    ) -> None:
        decoded: dict[str, DecodedValue] = {}
        for s in node.signals:
            if truncated_bits >= 0 and s.end_bit > truncated_bits:
                continue
            raw = self.extract(s, x, xb)
            if scaling:
                try:
                    value = s.conv.raw_to_scaled(raw, decode_choices)
                except (ValueError, OverflowError) as exc:
                    raise DecodeError(
                        f'Cannot decode raw value {raw!r} of signal "{s.name}" in message '
                        f'"{self.name}": {exc}.'
                    ) from None
            elif (
                decode_choices and s.choices and (c := cast("Any", s.choices).get(raw)) is not None
            ):
                value = c
            else:
                value = raw
            decoded[s.name] = value
        out.update(decoded)
        for selector, children in node.muxes.items():
            if truncated_bits >= 0 and selector not in decoded:
                continue
            sig = next(s for s in node.signals if s.name == selector)
            number = self.mux_number(sig, decoded[selector])
            child = children.get(number)
            if child is None:
                raise self.bad_mux(selector, children, number)
            self._decode_node(child, x, xb, scaling, decode_choices, truncated_bits, out)

    def mux_number(self, s: _Sig, value: Any) -> int:
        """``Message._get_mux_number`` on a decoded selector value."""
        try:
            if isinstance(value, (str, NamedSignalValue)):
                return int(s.conv.choice_to_number(str(value)))
            return int(value)
        except (KeyError, ValueError, OverflowError, TypeError) as exc:
            raise DecodeError(
                f'Cannot use value {value!r} of multiplexer "{s.name}" in message "{self.name}": '
                f"{exc}."
            ) from None

    def bad_mux(self, selector: str, children: Mapping[int, _Node], number: Any) -> DecodeError:
        return DecodeError(
            f'Expected multiplexer id {_format_or(sorted(children))} for multiplexer "{selector}" '
            f'in message "{self.name}", but got {number}.'
        )


# --------------------------------------------------------------------------- code generation


class _Generator:
    """Builds the Python source of one message's encoder/decoder variants."""

    def __init__(self, message: Message, sigs: list[_Sig], root: _Node, ns: dict[str, Any]) -> None:
        self.message = message
        self.name = message.name
        self.length = message.length
        self.sigs = sigs
        self.root = root
        self.ns = ns
        self.n_const = 0
        self.funcs: dict[str, str] = {}  # generated function name -> source (dedup of nodes)
        self.node_ids: dict[int, int] = {}

    # ---- small helpers

    def const(self, value: Any, prefix: str = "_K") -> str:
        """A literal for ``value`` when it round-trips exactly, else a namespace name."""
        if type(value) is int or (type(value) is float and math.isfinite(value)):
            text = repr(value)
            return f"({text})" if text.startswith("-") else text
        return self.bind(value, prefix)

    def bind(self, value: Any, prefix: str = "_K") -> str:
        self.n_const += 1
        key = f"{prefix}{self.n_const}"
        self.ns[key] = value
        return key

    def node_id(self, node: _Node) -> int:
        return self.node_ids.setdefault(id(node), len(self.node_ids))

    def _provable(self, s: _Sig) -> bool:
        """Strict scaled encoding: the range check already bounds the raw value."""
        if s.is_float or s.lo is None or s.hi is None or s.length > _EXACT_DIVISION_BITS:
            return False
        if s.kind == "other":
            return False
        if s.choices is not None and not all(
            type(k) is int and s.raw_min <= k <= s.raw_max for k in s.choices
        ):
            return False
        if s.inv is not None and not all(
            type(k) is int and s.raw_min <= k <= s.raw_max for k in s.inv.values()
        ):
            return False
        try:
            a = s.conv.numeric_scaled_to_raw(s.lo)
            b = s.conv.numeric_scaled_to_raw(s.hi)
        except (TypeError, ValueError, OverflowError, ZeroDivisionError):
            return False
        if type(a) is not int or type(b) is not int:
            return False
        return s.raw_min <= min(a, b) and max(a, b) <= s.raw_max

    # ---- encode

    def _to_raw(self, s: _Sig, scaling: bool, strict: bool, out: list[str], ind: str) -> None:
        """Lines computing ``r<i>`` from ``v<i>`` (and the strict range check)."""
        v = f"v{s.idx}"
        r = f"r{s.idx}"
        body = ind + "    " if s.inv else ind
        if s.inv:
            out.append(f"{ind}if {v}.__class__ is str:")
            out.append(f"{ind}    {r} = {self.bind(s.inv, '_INV')}[{v}]")
            out.append(f"{ind}else:")
        base = s.base
        kind = s.kind
        if not scaling or kind == "identity":
            out.append(f"{body}{r} = {v}" if s.is_float else f"{body}{r} = round({v})")
        elif kind in ("linint", "linear"):
            scale = base.scale
            offset = base.offset
            # ``v - 0`` is ``v``; ``(v - 0.0) / s`` is ``v / s`` for a float ``s`` (both
            # convert an int ``v`` to float first) unless -0.0 flips the sign of a float raw
            drop_offset = _is_zero(offset) and (
                type(offset) is int
                or (type(scale) is float and not (s.is_float and _negative_zero(offset)))
            )
            keep_offset = not drop_offset
            shifted = f"({v} - {self.const(offset)})" if keep_offset else v
            if kind == "linint" and scale == 1:
                out.append(f"{body}{r} = round({shifted})")
            elif kind == "linint" and s.length > _EXACT_DIVISION_BITS:
                sc = self.const(scale)
                out.append(f"{body}{r} = {shifted}")
                out.append(f"{body}q{s.idx}, m{s.idx} = divmod({r}, {sc})")
                out.append(f"{body}{r} = round(q{s.idx}) if m{s.idx} == 0 else round({r} / {sc})")
            elif s.is_float:
                out.append(f"{body}{r} = {shifted} / {self.const(scale)}")
            else:
                out.append(f"{body}{r} = round({shifted} / {self.const(scale)})")
        else:
            out.append(f"{body}{r} = {self.bind(s.conv.numeric_scaled_to_raw, '_CV')}({v})")
        if strict:
            if scaling:
                physical = v
            else:
                physical = f"p{s.idx}"
                out.append(f"{body}{physical} = {self._scaled_expr(s, v)}")
            tests = []
            if s.lo is not None:
                tests.append(f"{physical} < {self.const(s.lo)}")
            if s.hi is not None:
                tests.append(f"{physical} > {self.const(s.hi)}")
            if tests:
                cond = " or ".join(tests)
                if s.choices:
                    member = r if scaling else v
                    cond = f"{member} not in {self.bind(s.choices, '_CH')} and ({cond})"
                out.append(f"{body}if {cond}:")
                out.append(f"{body}    raise _Miss")

    def _raw_check(self, s: _Sig, out: list[str], ind: str) -> None:
        r = f"r{s.idx}"
        if s.signed:
            out.append(f"{ind}if ({r} + {s.half}) >> {s.length}:")
        else:
            out.append(f"{ind}if {r} >> {s.length}:")
        out.append(f"{ind}    raise _Miss")

    def _bits(self, s: _Sig, shift: int) -> str:
        r = f"r{s.idx}"
        if s.is_float:
            term = f"_fb({self.bind(_FLOAT_PACK[s.length], '_PF')}({r}), 'little')"
        elif s.signed:
            term = f"({r} & {s.mask})"
        else:
            term = r
        return f"{term} << {shift}" if shift else term

    def _struct_layout(self, node: _Node) -> tuple[str, list[tuple[int, str, list[_Sig]]]] | None:
        """Encode layout for one struct.pack call, or None when the node needs integers.

        Returns the struct format and, in byte order, ``(offset, code, signals)``:
        an aligned field has one signal; a ``B`` byte field holds sub-byte signals.
        """
        endian: str | None = None
        fields: dict[int, tuple[str, list[_Sig]]] = {}
        for s in node.signals:
            if s.aligned is not None:
                code, offset, e = s.aligned
                if s.length > 8:
                    if endian is not None and endian != e:
                        return None
                    endian = e
                fields[offset] = (code, [s])
            elif s.sub_byte is not None:
                k = s.sub_byte[0]
                entry = fields.get(k)
                if entry is None:
                    fields[k] = ("B", [s])
                elif entry[1][0].sub_byte is not None:
                    entry[1].append(s)
                else:
                    return None
            else:
                return None
        fmt = endian or "<"
        layout: list[tuple[int, str, list[_Sig]]] = []
        at = 0
        for offset in sorted(fields):
            code, members = fields[offset]
            if offset < at:
                return None
            if offset > at:
                fmt += f"{offset - at}x"
            fmt += code
            layout.append((offset, code, members))
            at = offset + struct.calcsize("<" + code)
        if at > self.length:
            return None
        if at < self.length:
            fmt += f"{self.length - at}x"
        return fmt, layout

    def _encode_node_body(
        self, node: _Node, scaling: bool, strict: bool, out: list[str], ind: str, is_root: bool
    ) -> tuple[list[str], list[str], list[str]]:
        """Lookups, mux dispatch, conversions and checks of one node.

        Returns the little and big integer terms and the count terms of the branches.
        """
        for s in node.signals:
            out.append(f"{ind}v{s.idx} = values[{s.name!r}]")
        counts: list[str] = []
        branch_vars: list[str] = []
        for selector, children in node.muxes.items():
            sel = next(s for s in node.signals if s.name == selector)
            v = f"v{sel.idx}"
            m = f"m{sel.idx}"
            out.append(
                f"{ind}{m} = {v} if {v}.__class__ is int else _mux_enc({self.bind(sel, '_SIG')}, {v})"
            )
            table = {
                cid: self._encode_branch(child, scaling, strict) for cid, child in children.items()
            }
            table_name = self.bind({cid: self.ns[fn] for cid, fn in table.items()}, "_EB")
            out.append(f"{ind}b{sel.idx} = {table_name}[{m}](values)")
            branch_vars.append(f"b{sel.idx}")
            counts.append(f"b{sel.idx}[2]")
        if strict and is_root:
            total = " + ".join([str(len(node.signals)), *counts])
            out.append(f"{ind}if len(values) != {total}:")
            out.append(f"{ind}    raise _Miss")
        provable = scaling and strict
        little: list[str] = []
        big: list[str] = []
        for s in node.signals:
            self._to_raw(s, scaling, strict, out, ind)
            if not s.is_float and not (provable and self._provable(s)):
                self._raw_check(s, out, ind)
            (little if s.little else big).append(self._bits(s, s.pos))
        for b in branch_vars:
            little.append(f"{b}[0]")
            big.append(f"{b}[1]")
        return little, big, counts

    def _encode_branch(self, node: _Node, scaling: bool, strict: bool) -> str:
        fname = f"_eb{int(scaling)}{int(strict)}_{self.node_id(node)}"
        if fname in self.funcs:
            return fname
        self.funcs[fname] = ""  # reserve (recursion guard)
        out = [f"def {fname}(values):"]
        little, big, counts = self._encode_node_body(node, scaling, strict, out, "    ", False)
        count = " + ".join([str(len(node.signals)), *counts])
        out.append(f"    return ({' | '.join(little) or '0'}, {' | '.join(big) or '0'}, {count})")
        self._emit(fname, out)
        return fname

    def _emit(self, fname: str, lines: list[str]) -> None:
        text = "\n".join(lines) + "\n"
        self.funcs[fname] = text
        exec(compile(text, f"<rig.codec {self.name}.{fname}>", "exec"), self.ns)

    def _assemble(self, little: list[str], big: list[str]) -> str:
        n = self.length
        if not little and not big:
            return self.const(bytes(n), "_ZERO")
        if not big:
            return f"({' | '.join(little)}).to_bytes({n}, 'little')"
        if not little:
            return f"({' | '.join(big)}).to_bytes({n}, 'big')"
        return (
            f"({' | '.join(little)} | _fb(({' | '.join(big)}).to_bytes({n}, 'big'), 'little'))"
            f".to_bytes({n}, 'little')"
        )

    def _encode_root_body(self, scaling: bool, strict: bool, out: list[str], ind: str) -> None:
        node = self.root
        layout = None if node.muxes else self._struct_layout(node)
        if layout is None:
            little, big, _ = self._encode_node_body(node, scaling, strict, out, ind, True)
            out.append(f"{ind}return {self._assemble(little, big)}")
            return
        fmt, fields = layout
        for s in node.signals:
            out.append(f"{ind}v{s.idx} = values[{s.name!r}]")
        if strict:
            out.append(f"{ind}if len(values) != {len(node.signals)}:")
            out.append(f"{ind}    raise _Miss")
        provable = scaling and strict
        args: list[str] = []
        for _, code, members in fields:
            for s in members:
                self._to_raw(s, scaling, strict, out, ind)
                if s.sub_byte is not None and not (provable and self._provable(s)):
                    self._raw_check(s, out, ind)
            if code == "B" and members[0].sub_byte is not None:
                terms = []
                for s in members:
                    shift = cast("tuple[int, int]", s.sub_byte)[1]
                    terms.append(self._bits(s, shift))
                args.append(" | ".join(terms))
            else:
                args.append(f"r{members[0].idx}")
        packer = self.bind(struct.Struct(fmt).pack, "_P")
        out.append(f"{ind}return {packer}({', '.join(args)})")

    def encoder(self, scaling: bool, strict: bool, entry: bool) -> str:
        """Generate an encoder; ``entry`` is the public ``encode(values, *, ...)``."""
        fname = "encode" if entry else f"_enc{int(scaling)}{int(strict)}"
        out: list[str] = []
        if entry:
            out.append(f"def {fname}(values, scaling=True, strict=True):")
            out.append("    if not scaling or not strict:")
            out.append("        return _enc_variant(values, scaling, strict)")
        else:
            out.append(f"def {fname}(values):")
        out.append("    try:")
        self._encode_root_body(scaling, strict, out, "        ")
        out.append("    except Exception:")
        out.append("        pass")
        out.append(f"    return _ref_encode(values, {scaling}, {strict})")
        self._emit(fname, out)
        return fname

    # ---- decode

    def _scaled_expr(self, s: _Sig, raw: str) -> str:
        """cantools' ``raw_to_scaled(raw, decode_choices=False)`` of the numeric conversion."""
        kind = s.kind
        base = s.base
        if kind == "identity":
            return raw
        if kind in ("linint", "linear"):
            scale = base.scale
            offset = base.offset
            product = f"{raw} * {self.const(scale)}"
            int_raw = not s.is_float
            drop = _negative_zero(offset) or (
                _is_zero(offset)
                and int_raw
                and (
                    (type(scale) is int and type(offset) is int)
                    or (type(scale) is float and scale > 0)
                )
            )
            return f"({product})" if drop else f"({product} + {self.const(offset)})"
        return f"{self.bind(base.raw_to_scaled, '_RS')}({raw}, False)"

    def _raw_expr(self, s: _Sig, fields: dict[int, str], signed: bool = True) -> str:
        """Expression of the raw value of ``s`` (unsigned bits when ``signed`` is False).

        ``fields`` maps a signal index to a struct field name, or to
        ``"window:<var>:<base>:<end>"`` for a signal read from a window integer.
        """
        source = fields.get(s.idx)
        if source is not None and not source.startswith("window:"):
            return source
        if source is not None:
            _, var, base_text, end_text = source.split(":")
            base, end = int(base_text), int(end_text)
            expr = var
            if s.pos > base:
                expr = f"{expr} >> {s.pos - base}"
            if s.pos + s.length < end:
                expr = f"{expr} & {s.mask}"
        elif s.sub_byte is not None:
            k, shift = s.sub_byte
            expr = f"b{k}"
            if shift:
                expr = f"{expr} >> {shift}"
            if shift + s.length < 8:
                expr = f"{expr} & {s.mask}"
        else:
            var = "x" if s.little else "xb"
            expr = var
            if s.pos:
                expr = f"{expr} >> {s.pos}"
            if s.pos + s.length < 8 * self.length:
                expr = f"{expr} & {s.mask}"
        if s.is_float:
            unpack = self.bind(_FLOAT_UNPACK[s.length], "_UF")
            return f"{unpack}(({expr}).to_bytes({s.length // 8}, 'little'))[0]"
        if s.signed and signed:
            return f"((({expr}) ^ {s.half}) - {s.half})"
        return f"({expr})" if " " in expr else expr

    def _value_expr(self, s: _Sig, fields: dict[int, str], scaling: bool, choices: bool) -> str:
        use_choices = choices and bool(s.choices)
        if self._table_worthy(s, fields, scaling, use_choices):
            table = []
            for bits in range(1 << s.length):
                raw_value = bits - (1 << s.length) if s.signed and bits & s.half else bits
                table.append(self._decoded(s, raw_value, scaling, use_choices))
            # an unsigned index; a signed 8-bit struct field indexes from the end, as wanted
            return f"{self.bind(tuple(table), '_TB')}[{self._raw_expr(s, fields, signed=False)}]"
        if not use_choices:
            raw = self._raw_expr(s, fields)
            return self._scaled_expr(s, raw) if scaling else raw
        raw = self._raw_expr(s, fields)
        r = f"r{s.idx}"
        chn = self.bind(s.choices, "_CH")
        if scaling and s.is_float:
            return f"_float_choice({self.bind(s, '_SIG')}, {raw})"
        fallback = self._scaled_expr(s, r) if scaling else r
        return f"(c if (c := {chn}.get({r} := {raw})) is not None else {fallback})"

    @staticmethod
    def _decoded(s: _Sig, raw: int, scaling: bool, use_choices: bool) -> Any:
        """What cantools' ``decode_data`` returns for one raw value."""
        if scaling:
            return s.conv.raw_to_scaled(raw, use_choices)
        if use_choices and (c := cast("Any", s.choices).get(raw)) is not None:
            return c
        return raw

    @staticmethod
    def _table_worthy(s: _Sig, fields: dict[int, str], scaling: bool, use_choices: bool) -> bool:
        """Decode through a precomputed tuple indexed by the raw bits?

        Worth it (one subscript instead of sign extension, multiply and add,
        and no float allocation) for choices and signed values up to 8 bits
        and for scaled float results up to 12 bits (4096 entries).
        """
        if s.is_float:
            return False
        source = fields.get(s.idx)
        if source is not None and not source.startswith("window:") and s.length > 8:
            return False
        if s.length <= _SMALL_TABLE_BITS and (use_choices or s.signed):
            return True
        float_result = scaling and s.kind in ("linear", "other")
        return float_result and s.length <= _SCALED_TABLE_BITS

    def _decode_fields(
        self, node: _Node, out: list[str], ind: str, full: bool
    ) -> tuple[dict[int, str], bool]:
        """Lines that unpack one node's struct fields / bytes / integers.

        Returns the struct-field expressions per signal index and whether the
        lines already check the frame length (``full`` asks for it).
        """
        need_bytes: set[int] = {
            s.sub_byte[0] for s in node.signals if s.sub_byte is not None and s.aligned is None
        }
        aligned = [s for s in node.signals if s.aligned is not None]
        multi = [s for s in aligned if s.length > 8]
        little_multi = [s for s in multi if cast("tuple[str, int, str]", s.aligned)[2] == "<"]
        primary = "<" if little_multi or not multi else ">"
        groups: dict[str, dict[int, tuple[str, str]]] = {"<": {}, ">": {}}
        for s in aligned:
            code, offset, e = cast("tuple[str, int, str]", s.aligned)
            groups[e if s.length > 8 else primary][offset] = (code, f"u{s.idx}")
        fields = {s.idx: f"u{s.idx}" for s in aligned}
        checked = False
        if aligned:
            for k in sorted(need_bytes):
                if k not in groups[primary]:
                    groups[primary][k] = ("B", f"b{k}")
            need_bytes -= {k for k in need_bytes if k in groups[primary]}
            for e in (primary, ">" if primary == "<" else "<"):
                group = groups[e]
                if not group:
                    continue
                fmt = e
                at = 0
                names = []
                for offset in sorted(group):
                    code, var = group[offset]
                    if offset > at:
                        fmt += f"{offset - at}x"
                    fmt += code
                    names.append(var)
                    at = offset + struct.calcsize("<" + code)
                if at < self.length:
                    fmt += f"{self.length - at}x"
                unpack = self.bind(struct.Struct(fmt).unpack, "_U")
                target = ", ".join(names) + ("," if len(names) == 1 else "")
                if full and not checked:
                    out.append(f"{ind}try:")
                    out.append(f"{ind}    {target} = {unpack}(data)")
                    out.append(f"{ind}except _StructError:")
                    out.append(
                        f"{ind}    return _dec_len(data, scaling, decode_choices, allow_truncated)"
                    )
                    checked = True
                else:
                    out.append(f"{ind}{target} = {unpack}(data)")
        if full and not checked:
            out.append(f"{ind}if len(data) != {self.length}:")
            out.append(f"{ind}    return _dec_len(data, scaling, decode_choices, allow_truncated)")
            checked = True
        for k in sorted(need_bytes):
            out.append(f"{ind}b{k} = data[{k}]")
        rest = [s for s in node.signals if s.aligned is None and s.sub_byte is None]
        if any(s.little for s in rest):
            out.append(f"{ind}x = _fb(data, 'little')")
        if any(not s.little for s in rest):
            out.append(f"{ind}xb = _fb(data, 'big')")
        self._windows(rest, fields, out, ind)
        return fields, checked

    def _windows(self, rest: list[_Sig], fields: dict[int, str], out: list[str], ind: str) -> None:
        """Group neighbouring integer-read signals into <= 30-bit windows.

        Shifting and masking a 64-bit ``int`` allocates multi-digit integers;
        one shift per window and single-digit (< 2**30) operations inside it
        are cheaper.
        """
        total = 8 * self.length
        n = 0
        for var, members in (
            ("x", [s for s in rest if s.little]),
            ("xb", [s for s in rest if not s.little]),
        ):
            groups: list[list[_Sig]] = []
            for s in sorted(members, key=lambda s: s.pos):
                if groups and s.pos + s.length - groups[-1][0].pos <= _WINDOW_BITS:
                    groups[-1].append(s)
                else:
                    groups.append([s])
            for group in groups:
                if len(group) < 2:
                    continue
                base = group[0].pos
                end = max(s.pos + s.length for s in group)
                name = f"w{n}"
                n += 1
                expr = f"{var} >> {base}" if base else var
                if end < total:
                    expr = f"{expr} & {(1 << (end - base)) - 1}"
                out.append(f"{ind}{name} = {expr}")
                for s in group:
                    fields[s.idx] = f"window:{name}:{base}:{end}"

    def _decode_node_body(
        self, node: _Node, scaling: bool, choices: bool, out: list[str], ind: str, is_root: bool
    ) -> None:
        fields, _ = self._decode_fields(node, out, ind, is_root)
        selectors = {sel for sel in node.muxes}
        items = []
        for s in node.signals:
            expr = self._value_expr(s, fields, scaling, choices)
            if s.name in selectors:
                out.append(f"{ind}s{s.idx} = {expr}")
                expr = f"s{s.idx}"
            items.append((s.name, expr))
        if is_root:
            display = f"{{{', '.join(f'{n!r}: {e}' for n, e in items)}}}"
            if not node.muxes:
                out.append(f"{ind}return {display}")
                return
            out.append(f"{ind}d = {display}")
        else:
            for n, e in items:
                out.append(f"{ind}d[{n!r}] = {e}")
        for selector, children in node.muxes.items():
            sel = next(s for s in node.signals if s.name == selector)
            sv = f"s{sel.idx}"
            m = f"m{sel.idx}"
            out.append(
                f"{ind}{m} = {sv} if {sv}.__class__ is int else _mux_dec({self.bind(sel, '_SIG')}, {sv})"
            )
            table = {
                cid: self.ns[self._decode_branch(child, scaling, choices)]
                for cid, child in children.items()
            }
            tname = self.bind(table, "_DB")
            out.append(f"{ind}br = {tname}.get({m})")
            out.append(f"{ind}if br is None:")
            out.append(f"{ind}    raise _bad_mux({selector!r}, {tname}, {m})")
            out.append(f"{ind}br(data, d)")

    def _decode_branch(self, node: _Node, scaling: bool, choices: bool) -> str:
        fname = f"_db{int(scaling)}{int(choices)}_{self.node_id(node)}"
        if fname in self.funcs:
            return fname
        self.funcs[fname] = ""
        out = [f"def {fname}(data, d):"]
        self._decode_node_body(node, scaling, choices, out, "    ", False)
        if len(out) == 1:
            out.append("    pass")
        self._emit(fname, out)
        return fname

    def decoder(self, scaling: bool, choices: bool, entry: bool) -> str:
        """Generate a decoder; ``entry`` is the public ``decode(data, *, ...)``."""
        fname = "decode" if entry else f"_dec{int(scaling)}{int(choices)}"
        out: list[str] = []
        if entry:
            out.append(
                f"def {fname}(data, scaling=True, decode_choices=False, allow_truncated=False):"
            )
            out.append("    if not scaling or decode_choices:")
            out.append(
                "        return _dec_variant(data, scaling, decode_choices, allow_truncated)"
            )
        else:
            out.append(f"def {fname}(data, allow_truncated=False):")
            out.append(f"    scaling = {scaling}")
            out.append(f"    decode_choices = {choices}")
        self._decode_node_body(self.root, scaling, choices, out, "    ", True)
        if self.root.muxes:
            out.append("    return d")
        self._emit(fname, out)
        return fname


# --------------------------------------------------------------------------- public API


class CompiledMessage:
    """A DBC message with a generated encoder and decoder (see the module doc).

    ``encode`` and ``decode`` are instance attributes holding the generated
    functions themselves (no wrapper call on the hot path); their signatures::

        encode(values, *, scaling=True, strict=True) -> bytes
        decode(data, *, scaling=True, decode_choices=False, allow_truncated=False) -> dict
    """

    encode: _EncodeFn
    decode: _DecodeFn

    def __init__(self, message: Message) -> None:
        if message.is_container:
            raise CodecError(
                f'Message "{message.name}" is a container message; the rig codec does not support them.'
            )
        self.cantools_message: Message = message
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        self.is_extended_frame: bool = bool(message.is_extended_frame)
        self.is_fd: bool = bool(message.is_fd)
        self.length: int = int(message.length)
        self.cycle_time_ms: int | None = message.cycle_time
        self.senders: list[str] = list(message.senders)
        self.receivers: set[str] = set(message.receivers)
        self.signal_names: tuple[str, ...] = tuple(s.name for s in message.signals)
        self._signals: dict[str, Signal] = {s.name: s for s in message.signals}
        sigs = [_make_sig(message, i, s) for i, s in enumerate(message.signals)]
        self._sigs = sigs
        root = _build_tree(message, {s.name: s for s in sigs})
        _check_node(message, root, set())
        self._ref = _Reference(message, root)
        self._ns: dict[str, Any] = {
            "_fb": int.from_bytes,
            "_Miss": _Miss,
            "_StructError": struct.error,
            "_ref_encode": self._ref.encode,
            "_enc_variant": self._enc_variant,
            "_dec_variant": self._dec_variant,
            "_dec_len": self._dec_len,
            "_mux_enc": _mux_number_encode,
            "_mux_dec": self._ref.mux_number,
            "_bad_mux": self._ref.bad_mux,
            "_float_choice": self._float_choice,
        }
        self._gen = _Generator(message, sigs, root, self._ns)
        self._variants: dict[tuple[str, bool, bool], Callable[..., Any]] = {}
        self._lock = threading.Lock()  # generation shares the namespace and its counters
        self.encode = cast("_EncodeFn", self._ns[self._gen.encoder(True, True, entry=True)])
        self.decode = cast("_DecodeFn", self._ns[self._gen.decoder(True, False, entry=True)])

    @property
    def source(self) -> str:
        """The generated Python source (all variants generated so far)."""
        return "\n".join(text for text in self._gen.funcs.values() if text)

    def prepare(self) -> None:
        """Generate every encode/decode variant now instead of on first use.

        The defaults (``encode(values)``, ``decode(data)``) exist from the
        start; other flag combinations are generated lazily (about a
        millisecond once), which a real-time loop may want to do up front.
        """
        for scaling in (True, False):
            for flag in (True, False):
                self._variant(("e", scaling, flag))
                self._variant(("d", scaling, flag))

    def signal(self, name: str) -> Signal:
        """The cantools signal ``name``; a one-line ``UnknownSignalError`` when absent."""
        try:
            return self._signals[name]
        except KeyError:
            pass
        close = difflib.get_close_matches(name, self.signal_names, n=1)
        hint = f'; did you mean "{close[0]}"?' if close else "."
        raise UnknownSignalError(
            f'Unknown signal "{name}" in message "{self.name}"{hint}'
        ) from None

    def __repr__(self) -> str:
        ext = "x" if self.is_extended_frame else ""
        return f"CompiledMessage({self.name!r}, 0x{self.frame_id:x}{ext}, {self.length} bytes)"

    # ---- variants and slow paths (called from the generated code)

    def _variant(self, key: tuple[str, bool, bool]) -> Callable[..., Any]:
        fn = self._variants.get(key)
        if fn is None:
            with self._lock:
                fn = self._variants.get(key)
                if fn is None:
                    kind, scaling, flag = key
                    if kind == "e":
                        name = self._gen.encoder(scaling, flag, entry=False)
                    else:
                        name = self._gen.decoder(scaling, flag, entry=False)
                    fn = cast("Callable[..., Any]", self._ns[name])
                    self._variants[key] = fn
        return fn

    def _enc_variant(self, values: Mapping[str, Any], scaling: Any, strict: Any) -> bytes:
        result: bytes = self._variant(("e", bool(scaling), bool(strict)))(values)
        return result

    def _dec_variant(
        self, data: Data, scaling: Any, decode_choices: Any, allow_truncated: Any
    ) -> dict[str, DecodedValue]:
        fn = self._variant(("d", bool(scaling), bool(decode_choices)))
        result: dict[str, DecodedValue] = fn(data, allow_truncated)
        return result

    def _dec_len(
        self, data: Data, scaling: Any, decode_choices: Any, allow_truncated: Any
    ) -> dict[str, DecodedValue]:
        n = len(data)
        if n >= self.length:  # longer: cantools trims (allow_excess); equal: an odd buffer
            trimmed = bytes(data[: self.length])
            return cast(
                "dict[str, DecodedValue]",
                self.decode(
                    trimmed,
                    scaling=scaling,
                    decode_choices=decode_choices,
                    allow_truncated=allow_truncated,
                ),
            )
        return self._ref.decode(data, bool(scaling), bool(decode_choices), bool(allow_truncated))

    def _float_choice(self, s: _Sig, raw: float) -> DecodedValue:
        try:
            value: DecodedValue = s.conv.raw_to_scaled(raw, True)
        except (ValueError, OverflowError) as exc:
            raise DecodeError(
                f'Cannot decode raw value {raw!r} of signal "{s.name}" in message "{self.name}": {exc}.'
            ) from None
        return value

    # reference implementations, for tests and debugging
    def _reference_encode(
        self, values: Mapping[str, Any], scaling: bool = True, strict: bool = True
    ) -> bytes:
        return self._ref.encode(values, scaling, strict)

    def _reference_decode(
        self,
        data: Data,
        scaling: bool = True,
        decode_choices: bool = False,
        allow_truncated: bool = False,
    ) -> dict[str, DecodedValue]:
        return self._ref.decode(data, scaling, decode_choices, allow_truncated)


def _mux_number_encode(s: _Sig, value: Any) -> int:
    """``Message._get_mux_number`` on an input value (any failure leaves the fast path)."""
    if isinstance(value, (str, NamedSignalValue)):
        return int(s.conv.choice_to_number(str(value)))
    return int(value)


class CompiledDatabase:
    """All messages of a cantools database, compiled."""

    def __init__(self, db: Database, name: str = "") -> None:
        self.database = db
        self.name = name
        self.messages: list[CompiledMessage] = [compile_message(m) for m in db.messages]
        self._by_name = {m.name: m for m in self.messages}
        self._by_id = {(m.frame_id, m.is_extended_frame): m for m in self.messages}

    def get_message_by_name(self, name: str) -> CompiledMessage:
        """The message ``name``; a one-line ``UnknownMessageError`` (ConfigError, KeyError)."""
        try:
            return self._by_name[name]
        except KeyError:
            pass
        close = difflib.get_close_matches(name, list(self._by_name), n=1)
        hint = f'; did you mean "{close[0]}"?' if close else "."
        where = f'DBC "{self.name}"' if self.name else "the DBC"
        raise UnknownMessageError(f'Unknown message "{name}" in {where}{hint}') from None

    def get_message_by_frame_id(
        self, frame_id: int, is_extended: bool = False
    ) -> CompiledMessage | None:
        """The message with this frame id and frame format, or None."""
        return self._by_id.get((frame_id, bool(is_extended)))

    def __repr__(self) -> str:
        return f"CompiledDatabase({self.name!r}, {len(self.messages)} messages)"


def compile_message(message: Message) -> CompiledMessage:
    """Generate the encoder/decoder of one cantools message."""
    return CompiledMessage(message)


def compile_database(db: Database, *, name: str = "") -> CompiledDatabase:
    """Compile every message of ``db``; ``name`` (e.g. the DBC file name) is used in errors."""
    return CompiledDatabase(db, name)
