"""The JSON payloads of a run log's channels, as bytes: one encoding for every place that sends them.

The MCAP writer (:mod:`rig.log.writer`) and the live stream (:mod:`rig.live`) put the same bytes on
the same topics (:mod:`rig.log.schemas`), so a Foxglove layout made for a recorded log reads the
live stream too. Everything here is built for the loop thread:

* :class:`ObjectEncoder`: a flat object (``/signals/<Message>``, ``/nodes/<node>``). While its
  samples keep one numeric layout (the same keys, int or float values) it fills a bytes template
  with one ``%r`` per value from an ``operator.itemgetter`` of its keys and checks the result by
  stripping number characters (a bool, NaN/inf, a str or a numpy scalar's repr leaves letters
  behind and takes the general path, which writes ``null`` for non-finite floats);
* :class:`FrameEncoder`: a ``rig.CanFrame`` (``/can/rx``, ``/can/tx``): the JSON around the base64
  of the data is cached per frame layout (id, length, flags, bus, message);
* :func:`dumps`: any JSON-able mapping (statistics, events, test records), strict (no NaN).
"""

from __future__ import annotations

import binascii
import itertools
import json
import math
import operator
from collections.abc import Callable, Mapping
from json.encoder import encode_basestring
from typing import TYPE_CHECKING, Any, Final, cast

if TYPE_CHECKING:
    import can

FLAG_NAMES: Final = ("extended", "fd", "error", "remote", "brs", "esi")
#: (extended, fd, error, remote, brs, esi) -> the JSON fragment of the six booleans
FRAME_FLAGS: Final[dict[tuple[bool, ...], bytes]] = {
    combo: ",".join(
        f'"{name}":{"true" if on else "false"}' for name, on in zip(FLAG_NAMES, combo, strict=True)
    ).encode()
    for combo in itertools.product((False, True), repeat=6)
}
#: a frame's JSON: FRAME_HEAD % (bus, id, flags, dlc) + base64 + FRAME_TAIL % message
FRAME_HEAD: Final = b'{"bus":%b,"id":%d,%b,"dlc":%d,"data":"'
FRAME_TAIL: Final = b'","message":%b}'
#: every character of an int or float repr (digits, sign, point, exponent)
NUMBER_CHARS: Final = b"0123456789-+.e"
#: frame layouts a FrameEncoder keeps; a flood of distinct ids empties the cache instead of growing it
FRAME_CACHE_SIZE: Final = 4096

_STRICT_JSON = json.JSONEncoder(allow_nan=False, separators=(",", ":"), check_circular=False)
_FLOAT_REPR = float.__repr__
_B2A = binascii.b2a_base64


def json_value(value: Any) -> str:
    """One value as JSON text; non-finite floats become null (JSON has no NaN). TypeError if it has
    no JSON form."""
    kind = type(value)
    if kind is float:
        return _FLOAT_REPR(value) if value - value == 0.0 else "null"
    if kind is bool:
        return "true" if value else "false"
    if kind is int:
        return str(value)
    if kind is str:
        return encode_basestring(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(int(value))
    if isinstance(value, float):
        return json_value(float(value))
    if isinstance(value, str):
        return encode_basestring(str(value))
    if value is None:
        return "null"
    item = getattr(value, "item", None)  # numpy scalar
    if callable(item):
        return json_value(item())
    name = getattr(value, "name", None)  # cantools NamedSignalValue
    if isinstance(name, str) and hasattr(value, "value"):
        return encode_basestring(name)
    raise TypeError(type(value).__name__)


def plain(value: Any) -> Any:
    """A JSON-able copy of ``value``: non-finite floats -> None, numpy -> Python, tuples -> lists.
    TypeError (the type's name) for a value with no JSON form."""
    if isinstance(value, bool | int | str) or value is None:
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    item = getattr(value, "item", None)
    if callable(item):
        return plain(item())
    name = getattr(value, "name", None)
    if isinstance(name, str) and hasattr(value, "value"):
        return name
    raise TypeError(type(value).__name__)


def dumps(value: Mapping[str, Any]) -> bytes:
    """Compact strict JSON of a mapping (non-finite floats as null); TypeError (the offending type's
    name) when a value has no JSON form."""
    try:
        return _STRICT_JSON.encode(value).encode()
    except (TypeError, ValueError):
        pass
    return _STRICT_JSON.encode(plain(value)).encode()


def _no_getter(values: Mapping[str, Any]) -> Any:
    raise KeyError


class ObjectEncoder:
    """Samples of one flat object channel as JSON bytes (keys in the order of the sample).

    While the samples keep one layout (the same keys in the same order, every value an int or a
    float) :meth:`fast` uses the layout's pre-built pieces: ``getter`` (``operator.itemgetter`` of
    the keys: the values as a tuple in template order, a ``KeyError`` for a missing key),
    ``template`` (bytes, one ``%r`` per value) and ``skeleton`` (the template's text without number
    characters: a formatted sample stripped of them equals it only if every value came out as a
    number).
    """

    __slots__ = ("getter", "keys", "n", "skeleton", "template", "types")

    def __init__(self) -> None:
        self.keys: tuple[str, ...] = ()
        self.types: tuple[type, ...] = ()
        self.template: bytes | None = None  # None: no numeric layout (yet)
        self.skeleton = b""
        self.n = -1
        self.getter: Callable[[Mapping[str, Any]], Any] = _no_getter

    def __call__(self, values: Mapping[str, Any]) -> bytes:
        """The JSON of one sample (TypeError/AttributeError: not a mapping of JSON-able values)."""
        return self.fast(values) or self.encode(values)

    def fast(self, values: Mapping[str, Any]) -> bytes | None:
        """The JSON of a sample in the channel's numeric layout, or None (then :meth:`encode`)."""
        template = self.template
        if template is None:
            return None
        try:
            if len(values) != self.n:
                return None
            payload: bytes = template % self.getter(values)
        except Exception:  # a missing key, not a Mapping, a failing __repr__: the slow path says
            return None
        if payload.translate(None, NUMBER_CHARS) != self.skeleton:
            return None  # a bool, NaN/inf, a str, a numpy scalar's repr ...: not a JSON number
        return payload

    def encode(self, values: Mapping[str, Any]) -> bytes:
        """The JSON of any sample (and the numeric layout learnt from it, for the next ones)."""
        vals = tuple(values.values())
        types = tuple(map(type, vals))
        keys = tuple(values)
        if keys and all(t is float or t is int for t in types):
            if keys != self.keys or types != self.types or self.template is None:
                self._layout(keys, types)
            try:
                total = sum(vals)
                if total - total == 0:  # all finite
                    return cast("bytes", self.template) % vals
            except OverflowError:
                pass
        parts = [
            encode_basestring(str(k)) + ":" + json_value(v)
            for k, v in zip(keys, vals, strict=True)
        ]
        return ("{" + ",".join(parts) + "}").encode()

    def _layout(self, keys: tuple[str, ...], types: tuple[type, ...]) -> None:
        """(Re)build the fast pieces for this key/type layout."""
        quoted = [encode_basestring(str(k)).encode() for k in keys]
        self.keys, self.types = keys, types
        self.template = b"{" + b",".join(q.replace(b"%", b"%%") + b":%r" for q in quoted) + b"}"
        self.skeleton = (b"{" + b",".join(q + b":" for q in quoted) + b"}").translate(
            None, NUMBER_CHARS
        )
        self.n = len(keys)
        if len(keys) == 1:
            key = keys[0]
            self.getter = lambda values: (values[key],)
        else:
            self.getter = operator.itemgetter(*keys)


class FrameEncoder:
    """``can.Message`` -> its ``rig.CanFrame`` JSON, the bytes the MCAP writer logs for it.

    A frame's layout (id, length, flags, bus, message) is formatted once and cached (at most
    :data:`FRAME_CACHE_SIZE`); a frame then costs one lookup, the base64 and a join. The frames
    given are the loop's, already checked as CAN frames (``Rig._receive``); a value that is not one
    raises TypeError or AttributeError.
    """

    __slots__ = ("_cache", "_names")

    def __init__(self) -> None:
        self._cache: dict[tuple[Any, ...], tuple[bytes, bytes]] = {}
        self._names: dict[str, bytes] = {}

    def __call__(self, frame: can.Message, bus: str, message: str) -> bytes:
        data = frame.data
        key = (frame.arbitration_id, len(data), bus, message, frame.is_extended_id, frame.is_fd,
               frame.is_error_frame, frame.is_remote_frame, frame.bitrate_switch,
               frame.error_state_indicator)
        pieces = self._cache.get(key)
        if pieces is None or frame.is_remote_frame:
            pieces = self._layout(frame, bus, message)
            if not frame.is_remote_frame:  # a remote frame's dlc is its own
                if len(self._cache) >= FRAME_CACHE_SIZE:
                    self._cache.clear()
                self._cache[key] = pieces
        return pieces[0] + _B2A(data, newline=False) + pieces[1]

    def _json_str(self, text: str) -> bytes:
        cached = self._names.get(text)
        if cached is None:
            if len(self._names) >= FRAME_CACHE_SIZE:
                self._names.clear()
            cached = self._names[text] = encode_basestring(str(text)).encode()
        return cached

    def _layout(self, frame: can.Message, bus: str, message: str) -> tuple[bytes, bytes]:
        flags = FRAME_FLAGS[(bool(frame.is_extended_id), bool(frame.is_fd), bool(frame.is_error_frame),
                             bool(frame.is_remote_frame), bool(frame.bitrate_switch),
                             bool(frame.error_state_indicator))]
        dlc = frame.dlc if frame.is_remote_frame else len(frame.data)
        head = FRAME_HEAD % (self._json_str(bus), int(frame.arbitration_id), flags, dlc)
        return head, FRAME_TAIL % self._json_str(message or "")
