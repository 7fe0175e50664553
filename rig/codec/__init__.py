"""Generated fast codec for DBC messages, bit-identical to cantools.

``compile_message`` turns one cantools :class:`~cantools.database.can.Message`
into a :class:`CompiledMessage` whose ``encode``/``decode`` are Python
functions *generated from the message definition*: source text is built per
message (constants inlined, one branch per multiplexer id) and ``exec``-ed.
``CompiledMessage.source`` holds that text for debugging.

* :mod:`rig.codec.message` - :class:`CompiledMessage`, :func:`compile_message`,
  :class:`UnknownSignalError`.
* :mod:`rig.codec.database` - :class:`CompiledDatabase`, :func:`compile_database`,
  :class:`UnknownMessageError`.
* :mod:`rig.codec.tree` - the signal tree: per-signal descriptors and the multiplexer
  tree as cantools builds it, checked at compile time; the value types.
* :mod:`rig.codec.generator` - the code generator (and how the generated code is fast).
* :mod:`rig.codec.reference` - the reference path, cantools step by step.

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

from rig.codec.database import CompiledDatabase, UnknownMessageError, compile_database
from rig.codec.message import CompiledMessage, UnknownSignalError, compile_message
from rig.codec.tree import DecodedValue, SignalValue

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
