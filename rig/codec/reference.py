"""The reference path: cantools' encode/decode step by step, slow and exact.

:class:`_Reference` follows cantools 45 (``Message.encode(..., strict=True)``,
``Message.decode``) on the signal tree of :mod:`rig.codec.tree`. The generated code
calls it whenever its fast path does not expect the input (a missing or extra signal,
a value out of range, a ``NamedSignalValue``, a float32 overflow, NaN ...), so it
either produces cantools' bytes or raises the one-line
:class:`~rig.errors.EncodeError` / :class:`~rig.errors.DecodeError`. It also decodes
short frames (``allow_truncated``) and serves the tests as the second implementation.
"""

from __future__ import annotations

import ctypes
import operator
import struct
import sys
from collections.abc import Mapping, Sequence
from typing import Any, cast

from cantools.database.can import Message
from cantools.database.namedsignalvalue import NamedSignalValue

from rig.codec.tree import _FLOAT_PACK, _FLOAT_UNPACK, Data, DecodedValue, _Node, _Sig
from rig.errors import DecodeError, EncodeError

_MAX_LISTED = 8  # choices/names listed in an error message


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


class _Reference:
    """cantools' algorithm step by step, on the signal tree: errors and odd inputs."""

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
