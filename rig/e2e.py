"""AUTOSAR E2E profile 1 protection (CRC8 SAE J1850 + 4-bit alive counter).

The convention of docs/ARCHITECTURE.md: every protected message carries
``<Message>_CRC`` (8 bits filling one byte) and ``<Message>_Counter`` (4 bits
filling one nibble of another byte), laid out as :func:`rig.dbc.e2e_layout`
accepts them (the one place of those rules, shared with ``rig dbc check``); the
Data ID is the message attribute ``E2E_DataID`` or, when absent,
``frame_id & 0xFFFF``. The CRC runs over the Data ID low byte, the Data ID high
byte, then every payload byte except the CRC byte, in order (P01, DataIDMode
BOTH, any CRCOffset).

* :func:`crc8_j1850` is the table-driven CRC (poly 0x1D; with the defaults
  init 0xFF / xor-out 0xFF it is CRC-8/SAE-J1850, check value 0x4B).
* :func:`e2e_spec` reads a message's protection from its signals/attributes
  (layout: :class:`rig.dbc.E2ELayout`).
* :class:`E2ETransmitter` sets the counter (0..14, then 0 again; 15 is never
  sent), encodes with the compiled codec and writes the CRC computed from the
  encoded bytes.
* :class:`E2EReceiver` checks the CRC (from the bytes, no decoding), then the
  counter delta against the last accepted frame.

For each message the CRC is a generated, unrolled chain of table look-ups with
the Data ID bytes folded into the start value (see ``E2ESpec.crc_source``);
about 0.3 us for an 8-byte frame on the rig PC (``bench/bench_codec.py``).

Note on the CRC parameters: the AUTOSAR E2E library's P01 chains
``Crc_CalculateCRC8(.., start, IsFirstCall=FALSE)`` over the Data ID low byte, high byte and the
payload, starting from 0xFF, and XORs the result with 0xFF at the end. Because each non-first
call starts from ``start ^ 0xFF`` and ends with ``^ 0xFF``, the chain amounts to one CRC8 (poly
0x1D) with start 0x00 and no final XOR; those are the defaults here (``E2ESpec.crc_start``,
``crc_xor_out``), so frames interoperate with AUTOSAR ECUs.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rig.dbc import E2ELayout, e2e_data_id, e2e_layout
from rig.errors import DbcError

if TYPE_CHECKING:
    from cantools.database.can import Message

    from rig.codec import CompiledMessage

__all__ = [
    "COUNTER_MAX",
    "CRC8_TABLE",
    "P01_CRC_START",
    "P01_CRC_XOR_OUT",
    "E2EReceiver",
    "E2ESpec",
    "E2EStatus",
    "E2ETransmitter",
    "crc8_j1850",
    "e2e_spec",
]

P01_CRC_START = 0x00  # AUTOSAR P01 chaining, see the module docstring
P01_CRC_XOR_OUT = 0x00
COUNTER_MAX = 14  # P01 counts 0..14; 15 is invalid
_POLY = 0x1D


class E2EStatus(enum.Enum):
    """Result of one :meth:`E2EReceiver.check` (position = ``$e2e`` code in rig.loop)."""

    OK = 0
    REPEATED = 1
    WRONG_SEQUENCE = 2
    CRC_ERROR = 3
    NO_NEW_DATA = 4
    INITIAL = 5


def _make_table(poly: int) -> bytes:
    table = bytearray(256)
    for i in range(256):
        crc = i
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table[i] = crc
    return bytes(table)


#: CRC8 look-up table for polynomial 0x1D (MSB first, no reflection).
CRC8_TABLE = _make_table(_POLY)


def crc8_j1850(
    data: bytes | bytearray | memoryview, start: int = 0xFF, xor_out: int = 0xFF
) -> int:
    """CRC8 SAE J1850 (poly 0x1D) of ``data``; ``crc8_j1850(b"123456789") == 0x4B``."""
    table = CRC8_TABLE
    crc = start
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ xor_out


@dataclass(frozen=True)
class E2ESpec:
    """E2E profile 1 protection of one message: where (``layout``), Data ID, CRC parameters."""

    layout: E2ELayout
    data_id: int
    counter_max: int = COUNTER_MAX
    crc_start: int = P01_CRC_START
    crc_xor_out: int = P01_CRC_XOR_OUT

    def __post_init__(self) -> None:
        if not 0 <= self.data_id <= 0xFFFF:
            raise DbcError(
                f'Expected E2E Data ID from 0 to 65535 in message "{self.message}", but got {self.data_id}.'
            )
        if not 1 <= self.counter_max <= 254:
            raise DbcError(
                f'Expected E2E counter_max from 1 to 254 in message "{self.message}", but got '
                f"{self.counter_max}."
            )

    @property
    def message(self) -> str:
        return self.layout.message

    @property
    def crc_signal(self) -> str:
        return self.layout.crc_signal

    @property
    def counter_signal(self) -> str:
        return self.layout.counter_signal

    @property
    def crc_byte(self) -> int:
        return self.layout.crc_byte

    def counter_expression(self) -> str:
        """Python expression of the counter's raw value in frame ``d``."""
        layout = self.layout
        return f"(d[{layout.counter_byte}] >> {layout.counter_shift}) & 15"

    def crc_expression(self, length: int) -> str:
        """Python expression of the CRC of frame ``d`` (unrolled, Data ID folded in)."""
        state = CRC8_TABLE[CRC8_TABLE[self.crc_start ^ (self.data_id & 0xFF)] ^ (self.data_id >> 8)]
        expr = str(state)
        for i in range(length):
            if i != self.crc_byte:
                expr = f"T[{expr} ^ d[{i}]]"
        return f"{expr} ^ {self.crc_xor_out}"

    def crc_source(self, length: int) -> str:
        """Python source of the CRC function for ``length``-byte payloads."""
        return f"def crc(d):\n    return {self.crc_expression(length)}\n"

    def crc_function(self, length: int) -> Callable[[bytes | bytearray | memoryview], int]:
        """A fast CRC of the first ``length`` bytes of a frame (the CRC byte skipped)."""
        ns: dict[str, Any] = {"T": CRC8_TABLE}
        exec(compile(self.crc_source(length), f"<rig.e2e {self.message}.crc>", "exec"), ns)
        fn: Callable[[bytes | bytearray | memoryview], int] = ns["crc"]
        return fn

    def crc(self, data: bytes | bytearray | memoryview) -> int:
        """The CRC of ``data`` (reference implementation, via :func:`crc8_j1850`)."""
        payload = bytes(data[: self.crc_byte]) + bytes(data[self.crc_byte + 1 :])
        head = bytes((self.data_id & 0xFF, self.data_id >> 8))
        return crc8_j1850(head + payload, self.crc_start, self.crc_xor_out)


def e2e_spec(message: CompiledMessage, db_message: Message | None = None) -> E2ESpec | None:
    """The E2E protection of ``message``, or None when it has no ``<Msg>_CRC``/``<Msg>_Counter``.

    The layout is :func:`rig.dbc.e2e_layout` of the message the codec was
    compiled from; the Data ID comes from ``db_message`` (default: that same
    message): attribute ``E2E_DataID``, else ``frame_id & 0xFFFF``. Raises
    DbcError (:class:`rig.dbc.E2ELayoutError` for the layout) when only one of
    the two signals exists or one breaks the layout rules.
    """
    source = message.cantools_message
    layout = e2e_layout(source)
    if layout is None:
        return None
    return E2ESpec(layout, e2e_data_id(db_message if db_message is not None else source))


class E2ETransmitter:
    """Protects the frames of one TX message: counter 0..counter_max cycling, CRC."""

    def __init__(self, message: CompiledMessage, spec: E2ESpec) -> None:
        spec.layout.check_fits(message.length)
        self.message = message
        self.spec = spec
        #: the counter value the next frame carries
        self.counter: int = 0
        self._crc = spec.crc_function(message.length)
        self._encode = message.encode
        self._crc_byte = spec.crc_byte
        self._modulo = spec.counter_max + 1

    def encode(self, values: Mapping[str, float | int | str]) -> bytes:
        """Encode ``values`` with the current counter and the CRC; advance the counter.

        ``values`` need not contain the counter and CRC signals (if they do, they
        are overridden). Encoding is strict: see :meth:`CompiledMessage.encode`.
        """
        spec = self.spec
        full = dict(values)
        full[spec.counter_signal] = self.counter
        full[spec.crc_signal] = 0
        data = self._encode(full)
        k = self._crc_byte
        frame = data[:k] + bytes((self._crc(data),)) + data[k + 1 :]
        self.counter = (self.counter + 1) % self._modulo
        return frame


class E2EReceiver:
    """Checks the frames of one RX message; keeps the counter state and statistics."""

    def __init__(
        self, message: CompiledMessage, spec: E2ESpec, *, max_delta_counter: int = 1
    ) -> None:
        spec.layout.check_fits(message.length)
        if not 1 <= max_delta_counter <= spec.counter_max:
            raise DbcError(
                f'Expected max_delta_counter from 1 to {spec.counter_max} for message "{message.name}", '
                f"but got {max_delta_counter}."
            )
        self.message = message
        self.spec = spec
        self.max_delta_counter = max_delta_counter
        self.last_counter: int | None = None
        self.last_status: E2EStatus = E2EStatus.INITIAL
        self.counts: dict[E2EStatus, int] = dict.fromkeys(E2EStatus, 0)
        self._modulo = spec.counter_max + 1
        #: generated: the received counter when the CRC matches, else -1 (IndexError: short)
        self.source = (
            "def crc_counter(d):\n"
            f"    if {spec.crc_expression(message.length)} != d[{spec.crc_byte}]:\n"
            "        return -1\n"
            f"    return {spec.counter_expression()}\n"
        )
        ns: dict[str, Any] = {"T": CRC8_TABLE}
        exec(compile(self.source, f"<rig.e2e {message.name}.check>", "exec"), ns)
        self._crc_counter: Callable[[bytes | bytearray | memoryview], int] = ns["crc_counter"]

    def check(self, data: bytes | bytearray | memoryview | None) -> E2EStatus:
        """Check one received frame (``None``: nothing received this cycle).

        CRC first (CRC_ERROR, also for a frame shorter than the message); then
        the counter: an invalid value (15) is WRONG_SEQUENCE; the first frame is
        INITIAL (treat it as OK); delta 0 is REPEATED; 1..max_delta_counter is
        OK; a larger delta is WRONG_SEQUENCE and resynchronises on the frame.
        REPEATED and CRC_ERROR frames leave the counter state unchanged.
        """
        if data is None:
            status = E2EStatus.NO_NEW_DATA
            self.last_status = status
            self.counts[status] += 1
            return status
        try:
            counter = self._crc_counter(data)
        except IndexError:  # shorter than the message
            counter = -1
        if counter < 0:
            status = E2EStatus.CRC_ERROR
        else:
            last = self.last_counter
            if counter >= self._modulo:
                status = E2EStatus.WRONG_SEQUENCE
            elif last is None:
                status = E2EStatus.INITIAL
                self.last_counter = counter
            else:
                delta = (counter - last) % self._modulo
                if delta == 0:
                    status = E2EStatus.REPEATED
                elif delta <= self.max_delta_counter:
                    status = E2EStatus.OK
                    self.last_counter = counter
                else:
                    status = E2EStatus.WRONG_SEQUENCE
                    self.last_counter = counter
        self.last_status = status
        self.counts[status] += 1
        return status

    def reset(self) -> None:
        """Forget the counter state (the next frame is INITIAL again); keep the counts."""
        self.last_counter = None
        self.last_status = E2EStatus.INITIAL
