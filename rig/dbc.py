"""Load DBC files strictly and check them for rig use.

``load_dbc`` wraps cantools' strict DBC loader so that every failure (missing
file, syntax error, overlapping signals, a signal outside its message ...)
becomes one :class:`~rig.errors.DbcError` whose message is a single line naming
the file and, where cantools tells, the line/column or the message.

``check_dbc`` then looks for what the rig needs beyond a parseable file: every
message has a sender, a ``GenMsgCycleTime`` > 0 and E2E profile 1 protection laid
out as :func:`e2e_layout` accepts it, with a unique ``E2E_DataID``; every
physical signal has a unit and a min/max that its raw bits can represent; frame
ids and signal names are unique; senders and receivers are nodes of ``BU_``;
lengths fit classic CAN or CAN FD. The command ``rig dbc check FILE...``
(rig/cli/dbc.py) prints those problems; ``load_checked_dbc`` (what ``rig run``
loads) raises the first error as one DbcError line.

E2E layout rules (docs/ARCHITECTURE.md), the one place both ``check_dbc`` and
``rig.e2e.e2e_spec`` take them from: a message is protected when it has
``<Message>_CRC`` or ``<Message>_Counter``, and then it needs both, as in AUTOSAR
E2E profile 1 with configurable offsets:

* the CRC: 8 bits unsigned, scale 1, offset 0, filling one whole byte of the
  payload (start bit 8k little-endian, or 8k+7 big-endian: the same byte k);
  AUTOSAR ``CRCOffset`` = 8k;
* the counter: 4 bits unsigned, scale 1, offset 0, filling one nibble (start bit
  4n little-endian, or 4n+3 big-endian), in a byte other than the CRC's;
  AUTOSAR ``CounterOffset`` = the bit of its LSB;
* neither is multiplexed (both are in every frame), both lie inside the payload.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from cantools.database.can import Database, Message, Signal

from rig.errors import DbcError

__all__ = [
    "CAN_FD_LENGTHS",
    "COUNTER_LENGTH",
    "CRC_LENGTH",
    "CYCLE_TIME_ATTRIBUTE",
    "E2E_DATA_ID_ATTRIBUTE",
    "MAX_DBC_BYTES",
    "E2ELayout",
    "E2ELayoutError",
    "Problem",
    "Severity",
    "check_dbc",
    "counter_signal_name",
    "crc_signal_name",
    "cycle_time_ms",
    "e2e_data_id",
    "e2e_layout",
    "load_checked_dbc",
    "load_dbc",
]

Severity = Literal["error", "warning"]

CYCLE_TIME_ATTRIBUTE = "GenMsgCycleTime"
E2E_DATA_ID_ATTRIBUTE = "E2E_DataID"
CRC_LENGTH = 8
COUNTER_LENGTH = 4
E2E_DATA_ID_MAX = 0xFFFF

CLASSIC_CAN_MAX_LENGTH = 8
CAN_FD_LENGTHS = frozenset((*range(9), 12, 16, 20, 24, 32, 48, 64))
STANDARD_ID_MAX = 0x7FF
EXTENDED_ID_MAX = 0x1FFFFFFF

# DBC files are cp1252 by convention (and cantools' default for them).
_DBC_ENCODING = "cp1252"
# cantools logs "Overwriting message ..." for duplicate ids/names; check_dbc reports those itself.
_CANTOOLS_LOGGERS = ("cantools.database.can.database", "cantools.database.can.message")
_IN_MESSAGE = re.compile(r'\bmessage "?([A-Za-z_][A-Za-z0-9_]*)"?')
_TEXTPARSER_PREFIX = re.compile(r"^Invalid syntax at line \d+, column \d+:\s*")
_MAX_DETAIL = 200  # characters of cantools' error text kept in a DbcError
#: the largest DBC file read (bytes); real DBCs are far smaller, /dev/zero is not one
MAX_DBC_BYTES = 16 * 1024 * 1024
_DBC_EXTENDED_FLAG = 0x80000000  # bit 31 of a BO_ id marks an extended frame
_INDEPENDENT_SIGNALS = "VECTOR__INDEPENDENT_SIG_MSG"  # Vector's pseudo message for unused signals
_UTF8_BOM_AS_CP1252 = b"\xef\xbb\xbf".decode(_DBC_ENCODING)
# A BO_ statement, or a string / line comment to skip (cantools' own token rules for those two).
_BO_STATEMENT = re.compile(
    r'"(?:\\"|[^"])*?"|//[^\n]*'
    r"|(?<![A-Za-z0-9_])BO_\s+(?P<id>\d+)\s+(?P<name>[A-Za-z0-9_]+)\s*:",
    re.DOTALL,
)


# --------------------------------------------------------------------------- helpers


def crc_signal_name(message: Message | str) -> str:
    """Name of the E2E CRC signal of ``message``: ``<Message>_CRC``."""
    name = message if isinstance(message, str) else message.name
    return f"{name}_CRC"


def counter_signal_name(message: Message | str) -> str:
    """Name of the E2E alive counter signal of ``message``: ``<Message>_Counter``."""
    name = message if isinstance(message, str) else message.name
    return f"{name}_Counter"


def _as_int(value: object) -> int | None:
    """An attribute value as an int, or None when it is not an integral number."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, str):
        try:
            number = float(value.strip())
        except ValueError:
            return None
        return int(number) if number.is_integer() else None
    return None


def _message_attribute(message: Message, name: str) -> object | None:
    """The raw value of DBC message attribute ``name`` set on ``message``, or None."""
    specifics = message.dbc
    if specifics is None:
        return None
    attribute = specifics.attributes.get(name)
    if attribute is None:
        return None
    value: object = attribute.value
    return value


def cycle_time_ms(message: Message) -> int | None:
    """The message cycle time in ms (``GenMsgCycleTime``), or None when it has none.

    cantools folds an attribute of 0 and the definition default into
    ``message.cycle_time``; the raw attribute is read as a fallback so that a
    database built by other means still answers.
    """
    value: object = message.cycle_time
    if value is None:
        value = _message_attribute(message, CYCLE_TIME_ATTRIBUTE)
    return _as_int(value)


def e2e_data_id(message: Message) -> int:
    """The E2E profile 1 Data ID of ``message``.

    The message attribute ``E2E_DataID`` when set, else ``frame_id & 0xFFFF``
    (docs/ARCHITECTURE.md). Raises DbcError when the attribute is not an integer
    from 0 to 65535.
    """
    raw = _message_attribute(message, E2E_DATA_ID_ATTRIBUTE)
    if raw is None:
        return message.frame_id & E2E_DATA_ID_MAX
    value = _as_int(raw)
    if value is None or not 0 <= value <= E2E_DATA_ID_MAX:
        raise DbcError(
            f'Expected attribute "{E2E_DATA_ID_ATTRIBUTE}" value from 0 to {E2E_DATA_ID_MAX} '
            f'in message "{message.name}", but got {raw!r}.'
        )
    return value


# --------------------------------------------------------------------------- E2E layout

_CRC_RULE = (
    f"{CRC_LENGTH} bits unsigned filling one byte (start bit 8k little-endian or 8k+7 "
    "big-endian) with scale 1 and offset 0, not multiplexed"
)
_COUNTER_RULE = (
    f"{COUNTER_LENGTH} bits unsigned filling one nibble (start bit 4n little-endian or 4n+3 "
    "big-endian) with scale 1 and offset 0, not multiplexed"
)


class E2ELayoutError(DbcError):
    """A message's E2E signals break the layout rules; one line, naming message and signal."""

    def __init__(self, text: str, message_name: str, signal_name: str | None) -> None:
        super().__init__(text)
        self.message_name = message_name
        #: the offending signal, None when the message lacks one of the pair
        self.signal_name = signal_name


@dataclass(frozen=True)
class E2ELayout:
    """Where E2E profile 1 protection sits in one message's payload (see :func:`e2e_layout`)."""

    message: str
    crc_signal: str
    counter_signal: str
    #: payload byte holding the CRC (AUTOSAR CRCOffset / 8)
    crc_byte: int
    #: payload bit of the counter's least significant bit, a multiple of 4 (AUTOSAR CounterOffset)
    counter_bit: int

    def __post_init__(self) -> None:
        if self.crc_byte < 0:
            raise E2ELayoutError(
                f'Expected E2E CRC signal "{self.crc_signal}" in message "{self.message}" at '
                f"byte 0 or later, but got byte {self.crc_byte}.",
                self.message,
                self.crc_signal,
            )
        if self.counter_bit < 0 or self.counter_bit % 4:
            raise E2ELayoutError(
                f'Expected E2E counter signal "{self.counter_signal}" in message "{self.message}" '
                f"at a bit that is a multiple of 4, but got bit {self.counter_bit}.",
                self.message,
                self.counter_signal,
            )
        if self.counter_byte == self.crc_byte:
            raise E2ELayoutError(
                f'Expected E2E counter signal "{self.counter_signal}" in message "{self.message}" '
                f"outside CRC byte {self.crc_byte}, but got bits {self.counter_bit}.."
                f"{self.counter_bit + COUNTER_LENGTH - 1}.",
                self.message,
                self.counter_signal,
            )

    @property
    def counter_byte(self) -> int:
        """Payload byte holding the counter."""
        return self.counter_bit // 8

    @property
    def counter_shift(self) -> int:
        """0 when the counter is the low nibble of its byte, 4 when it is the high one."""
        return self.counter_bit % 8

    def check_fits(self, length: int) -> None:
        """Raise E2ELayoutError unless CRC and counter lie inside a ``length``-byte payload."""
        for what, name, byte in (
            ("CRC", self.crc_signal, self.crc_byte),
            ("counter", self.counter_signal, self.counter_byte),
        ):
            if byte >= length:
                raise E2ELayoutError(
                    f'Expected E2E {what} signal "{name}" in message "{self.message}" within the '
                    f"{length}-byte payload, but got byte {byte}.",
                    self.message,
                    name,
                )


def _e2e_shape_ok(signal: Signal, length: int) -> bool:
    return (
        signal.length == length
        and not signal.is_signed
        and not signal.is_float
        and signal.scale == 1
        and signal.offset == 0
        and not signal.multiplexer_ids
    )


def _e2e_shape_error(message: Message, what: str, signal: Signal, rule: str) -> E2ELayoutError:
    muxed = ", multiplexed" if signal.multiplexer_ids else ""
    return E2ELayoutError(
        f'Expected E2E {what} signal "{signal.name}" in message "{message.name}" to be {rule}, '
        f"but got {_shape(signal)}{muxed}.",
        message.name,
        signal.name,
    )


def e2e_layout(message: Message) -> E2ELayout | None:
    """The E2E profile 1 layout of ``message``, or None when it has neither E2E signal.

    The rules are in this module's docstring; ``rig.e2e.e2e_spec`` and
    :func:`check_dbc` both take them from here. Raises :class:`E2ELayoutError`
    (one line naming message, signal, rule and what it got) when only one of the
    two signals exists or one breaks a rule.
    """
    signals = {signal.name: signal for signal in message.signals}
    crc_name, counter_name = crc_signal_name(message), counter_signal_name(message)
    crc, counter = signals.get(crc_name), signals.get(counter_name)
    if crc is None and counter is None:
        return None
    if crc is None or counter is None:
        present, missing = (crc_name, counter_name) if counter is None else (counter_name, crc_name)
        raise E2ELayoutError(
            f'Expected E2E signals "{crc_name}" and "{counter_name}" together in message '
            f'"{message.name}" (E2E profile 1 needs both), but got only "{present}"; '
            f'add "{missing}".',
            message.name,
            None,
        )
    little = crc.byte_order == "little_endian"
    if not _e2e_shape_ok(crc, CRC_LENGTH) or crc.start % 8 != (0 if little else 7):
        raise _e2e_shape_error(message, "CRC", crc, _CRC_RULE)
    little = counter.byte_order == "little_endian"
    if not _e2e_shape_ok(counter, COUNTER_LENGTH) or counter.start % 4 != (0 if little else 3):
        raise _e2e_shape_error(message, "counter", counter, _COUNTER_RULE)
    layout = E2ELayout(
        message=message.name,
        crc_signal=crc_name,
        counter_signal=counter_name,
        crc_byte=crc.start // 8,
        counter_bit=counter.start if little else counter.start - (COUNTER_LENGTH - 1),
    )
    layout.check_fits(message.length)
    return layout


def _one_line(text: str, limit: int = 0) -> str:
    """Collapse whitespace (and blank out unprintable characters) into one line.

    With ``limit`` > 0 the result is cut to about that many characters.
    """
    printable = "".join(ch if ch.isprintable() or ch.isspace() else "?" for ch in text)
    line = " ".join(printable.split())
    if limit > 0 and len(line) > limit:
        line = line[:limit].rstrip() + " ..."
    return line


def _fmt(value: float) -> str:
    """A number for an error message: integers without '.0', floats to 12 digits."""
    if float(value).is_integer():
        return str(int(value))
    return f"{value:.12g}"


# --------------------------------------------------------------------------- loading


class _DropRecords(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return False


@contextmanager
def _quiet_cantools() -> Iterator[None]:
    loggers = [logging.getLogger(name) for name in _CANTOOLS_LOGGERS]
    drop = _DropRecords()
    for logger in loggers:
        logger.addFilter(drop)
    try:
        yield
    finally:
        for logger in loggers:
            logger.removeFilter(drop)


def _undefined_attribute(file: str, exc: Exception, source: str) -> str | None:
    """cantools raises a bare KeyError for a BA_ whose attribute has no BA_DEF_."""
    if not isinstance(exc, KeyError) or not exc.args or not isinstance(exc.args[0], str):
        return None
    name = exc.args[0]
    pattern = re.compile(rf'^\s*BA_\s+"{re.escape(name)}"', re.MULTILINE)
    match = pattern.search(source)
    if match is None:
        return None
    line = source.count("\n", 0, match.start()) + 1
    return (
        f'{file}: line {line}: attribute "{name}" is set (BA_) but not defined '
        f'(expected a BA_DEF_ "{name}" before it)'
    )


def _describe_load_error(file: str, exc: Exception, source: str = "") -> str:
    """One line for a cantools/textparser load failure, naming file and line or message."""
    line = getattr(exc, "line", None)
    column = getattr(exc, "column", None)
    text = _one_line(str(exc), _MAX_DETAIL)
    if isinstance(line, int) and isinstance(column, int):
        detail = _TEXTPARSER_PREFIX.sub("", text) or type(exc).__name__
        return f"{file}: DBC syntax error at line {line} column {column}: {detail}"
    undefined = _undefined_attribute(file, exc, source)
    if undefined is not None:
        return undefined
    if not text:
        text = type(exc).__name__
    if not type(exc).__module__.startswith("cantools"):
        text = f"{type(exc).__name__}: {text}"
    match = _IN_MESSAGE.search(text)
    if match is not None:
        return f'{file}: message "{match.group(1)}": {text}'
    return f"{file}: cannot load DBC: {text}"


def _line_of(text: str, index: int) -> int:
    return text.count("\n", 0, index) + 1


@dataclass(frozen=True)
class _Declared:
    """A ``BO_`` statement as written in the file (before cantools merges anything)."""

    name: str
    raw_id: int
    line: int

    @property
    def frame_id(self) -> str:
        if self.raw_id & _DBC_EXTENDED_FLAG:
            return f"0x{self.raw_id & EXTENDED_ID_MAX:x} (extended)"
        return f"0x{self.raw_id:x}"


def _declared_messages(text: str) -> list[_Declared]:
    """The ``BO_`` statements of a DBC text, skipping strings and ``//`` comments."""
    found = []
    for match in _BO_STATEMENT.finditer(text):
        if match.group("name") is None or match.group("name") == _INDEPENDENT_SIGNALS:
            continue
        found.append(
            _Declared(match.group("name"), int(match.group("id")), _line_of(text, match.start()))
        )
    return found


def _check_declared_messages(text: str, file: str) -> None:
    """Raise DbcError for two ``BO_`` with one frame id or one name.

    cantools keys comments, attributes and value tables by frame id and keeps
    one message per name, so such a file loads as something other than what it
    says; this runs before cantools sees it.
    """
    by_id: dict[int, _Declared] = {}
    by_name: dict[str, _Declared] = {}
    for message in _declared_messages(text):
        first = by_id.setdefault(message.raw_id, message)
        if first is not message:
            raise DbcError(
                f'{file}: line {message.line}: message "{message.name}": Expected a frame id '
                f"used by no other message, but got {message.frame_id}, the id of message "
                f'"{first.name}" (line {first.line}).'
            )
        first = by_name.setdefault(message.name, message)
        if first is not message:
            raise DbcError(
                f'{file}: line {message.line}: message "{message.name}": Expected a message '
                f"name used once, but got it again (first at line {first.line}, frame id "
                f"{first.frame_id})."
            )


def _parse_dbc(text: str, file: str) -> Database:
    if text.startswith(_UTF8_BOM_AS_CP1252):
        raise DbcError(
            f"{file}: DBC syntax error at line 1 column 1: the file starts with a UTF-8 byte "
            "order mark (EF BB BF); DBC files are cp1252 text without one."
        )
    if not text.strip():
        raise DbcError(f"{file}: Expected DBC text (VERSION, BU_, BO_ ...), but the file is empty.")
    nul = text.find("\0")
    if nul >= 0:
        line = _line_of(text, nul)
        column = nul - text.rfind("\n", 0, nul)
        raise DbcError(
            f"{file}: DBC syntax error at line {line} column {column}: Expected DBC text, "
            "but got a NUL byte (a binary file?)."
        )
    _check_declared_messages(text, file)
    database = Database(strict=True)
    with _quiet_cantools():
        try:
            database.add_dbc_string(text)
        except Exception as exc:  # cantools raises Error, ParseError, KeyError, ValueError ...
            raise DbcError(_describe_load_error(file, exc, text)) from exc
    return database


def _read_dbc_text(path: str | Path) -> str:
    """The file's text as cantools reads it (cp1252, undecodable bytes replaced, universal
    newlines), read in at most ``MAX_DBC_BYTES`` + 1 bytes."""
    file = str(path)
    try:
        with open(path, "rb") as stream:
            data = stream.read(MAX_DBC_BYTES + 1)
    except OSError as exc:
        reason = exc.strerror or _one_line(str(exc)) or type(exc).__name__
        raise DbcError(f"{file}: cannot read DBC file: {reason}") from exc
    if len(data) > MAX_DBC_BYTES:
        raise DbcError(
            f"{file}: Expected a DBC file of at most {MAX_DBC_BYTES} bytes "
            f"({MAX_DBC_BYTES >> 20} MiB), but got more."
        )
    text = data.decode(_DBC_ENCODING, errors="replace")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def load_dbc(path: str | Path) -> Database:
    """Load a DBC file with cantools in strict mode.

    Strict mode rejects overlapping signals and signals that do not fit their
    message; before cantools parses the text, two ``BO_`` with one frame id or
    one name are rejected too (cantools would silently merge them). At most
    ``MAX_DBC_BYTES`` are read. Any failure is raised as DbcError with a
    one-line message such as
    ``dbc/x.dbc: DBC syntax error at line 12 column 3: ...`` or
    ``dbc/x.dbc: message "M": The signals A and B are overlapping in message M.``
    """
    return _parse_dbc(_read_dbc_text(path), str(path))


def load_checked_dbc(path: str | Path) -> Database:
    """:func:`load_dbc`, then :func:`check_dbc`: the DBC as ``rig run`` may use it.

    Raises DbcError (one line: file, message/signal, rule and value) for the first
    error-level problem of :func:`check_dbc`, naming how many more there are;
    warnings are accepted.
    """
    database = load_dbc(path)
    errors = [p for p in _Checker(database, str(path)).run() if p.is_error]
    if errors:
        more = f" ({len(errors) - 1} more: rig dbc check {path})" if len(errors) > 1 else ""
        raise DbcError(f"{errors[0]}{more}")
    return database


# --------------------------------------------------------------------------- checking


@dataclass(frozen=True)
class Problem:
    """One finding of :func:`check_dbc`; ``str()`` gives one line."""

    file: str
    message: str | None
    signal: str | None
    text: str
    severity: Severity = "error"

    def __str__(self) -> str:
        where = []
        if self.message is not None:
            where.append(f'message "{self.message}"')
        if self.signal is not None:
            where.append(f'signal "{self.signal}"')
        prefix = f"{self.file}: {' '.join(where)}:" if where else f"{self.file}:"
        level = "warning: " if self.severity == "warning" else ""
        return f"{prefix} {level}{self.text}"

    @property
    def is_error(self) -> bool:
        return self.severity == "error"


def _signal_bits(signal: Signal) -> list[int]:
    """Bit positions (byte * 8 + bit in byte) that ``signal`` occupies."""
    if signal.byte_order == "little_endian":
        return list(range(signal.start, signal.start + signal.length))
    bits = []
    position = signal.start  # MSB, DBC sawtooth numbering
    for _ in range(signal.length):
        bits.append(position)
        position = position + 15 if position % 8 == 0 else position - 1
    return bits


def _raw_range(signal: Signal) -> tuple[int, int]:
    if signal.is_signed:
        return -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
    return 0, (1 << signal.length) - 1


def _raw_description(signal: Signal) -> str:
    kind = "signed" if signal.is_signed else "unsigned"
    return (
        f"{signal.length}-bit {kind} raw with scale {_fmt(signal.scale)}, "
        f"offset {_fmt(signal.offset)}"
    )


def _shape(signal: Signal) -> str:
    kind = "signed" if signal.is_signed else "unsigned"
    if signal.is_float:
        kind = "float"
    return (
        f"{signal.length} bits {kind} {signal.byte_order.replace('_', '-')} at start bit "
        f"{signal.start} with scale {_fmt(signal.scale)} and offset {_fmt(signal.offset)}"
    )


class _Checker:
    def __init__(self, database: Database, file: str) -> None:
        self.database = database
        self.file = file
        self.problems: list[Problem] = []
        self.nodes = frozenset(node.name for node in database.nodes)
        self.node_list = (
            f"({', '.join(sorted(self.nodes))})" if self.nodes else "(BU_ lists no nodes)"
        )

    def add(
        self,
        message: str | None,
        signal: str | None,
        text: str,
        severity: Severity = "error",
    ) -> None:
        self.problems.append(Problem(self.file, message, signal, text, severity))

    # ----------------------------------------------------------------- database

    def run(self) -> list[Problem]:
        messages = list(self.database.messages)
        if not messages:
            self.add(None, None, "contains no messages")
        seen_names: dict[str, Message] = {}
        seen_ids: dict[tuple[int, bool], Message] = {}
        seen_data_ids: dict[int, Message] = {}
        for message in messages:
            first = seen_names.setdefault(message.name, message)
            if first is not message:
                self.add(message.name, None, "message name is defined more than once")
            key = (message.frame_id, message.is_extended_frame)
            first = seen_ids.setdefault(key, message)
            if first is not message:
                self.add(
                    message.name,
                    None,
                    f'frame id 0x{message.frame_id:x} is also used by message "{first.name}"',
                )
            data_id = self.check_message(message)
            if data_id is not None:
                first = seen_data_ids.setdefault(data_id, message)
                if first is not message:
                    self.add(
                        message.name,
                        None,
                        f"E2E Data ID {data_id} (0x{data_id:04x}) is also used by message "
                        f'"{first.name}"; each message needs its own "{E2E_DATA_ID_ATTRIBUTE}"',
                    )
        return self.problems

    # ----------------------------------------------------------------- message

    def check_message(self, message: Message) -> int | None:
        """Check one message; return its E2E Data ID when it has a valid one."""
        name = message.name
        id_max = EXTENDED_ID_MAX if message.is_extended_frame else STANDARD_ID_MAX
        if not 0 <= message.frame_id <= id_max:
            kind = "extended" if message.is_extended_frame else "standard"
            self.add(
                name,
                None,
                f"Expected {kind} frame id less than or equal to 0x{id_max:x}, "
                f"but got 0x{message.frame_id:x}.",
            )
        if not message.senders:
            self.add(name, None, "has no sender (BO_ transmitter is empty or Vector__XXX)")
        for sender in message.senders:
            if sender not in self.nodes:
                self.add(
                    name,
                    None,
                    f'Expected sender to be a node of BU_ {self.node_list}, but got "{sender}".',
                )
        cycle = cycle_time_ms(message)
        if cycle is None:
            self.add(name, None, f'has no "{CYCLE_TIME_ATTRIBUTE}" attribute (expected > 0 ms)')
        elif cycle <= 0:
            self.add(
                name,
                None,
                f'Expected attribute "{CYCLE_TIME_ATTRIBUTE}" greater than 0 ms, but got {cycle}.',
            )
        self.check_length(message)
        if not message.comment:
            self.add(name, None, "has no comment (CM_ BO_)", "warning")

        seen: set[str] = set()
        for signal in message.signals:
            if signal.name in seen:
                self.add(name, signal.name, "signal name is defined more than once in the message")
            seen.add(signal.name)
        self.check_layout(message)
        e2e_names = self.check_e2e_signals(message)
        for signal in message.signals:
            self.check_signal(message, signal, is_e2e=signal.name in e2e_names)
        return self.check_data_id(message)

    def check_length(self, message: Message) -> None:
        if message.is_fd:
            if message.length not in CAN_FD_LENGTHS:
                self.add(
                    message.name,
                    None,
                    "Expected CAN FD length 0-8, 12, 16, 20, 24, 32, 48 or 64 bytes, "
                    f"but got {message.length}.",
                )
        elif message.length > CLASSIC_CAN_MAX_LENGTH:
            self.add(
                message.name,
                None,
                f"Expected classic CAN length less than or equal to {CLASSIC_CAN_MAX_LENGTH} "
                f"bytes (the message is not CAN FD: VFrameFormat), but got {message.length}.",
            )

    def check_layout(self, message: Message) -> None:
        """Signals inside the payload and not overlapping (multiplexed ones are skipped)."""
        owner: dict[int, tuple[int, str]] = {}
        size = 8 * message.length
        for index, signal in enumerate(message.signals):
            bits = _signal_bits(signal)
            if any(not 0 <= bit < size for bit in bits):
                self.add(
                    message.name,
                    signal.name,
                    f"Expected signal bits within the {message.length}-byte payload, but got "
                    f"{signal.length} bits at start bit {signal.start}.",
                )
                continue
            if signal.multiplexer_ids:
                continue
            for bit in bits:
                other_index, other_name = owner.setdefault(bit, (index, signal.name))
                if other_index != index:
                    self.add(
                        message.name,
                        signal.name,
                        f'overlaps signal "{other_name}" at bit {bit}',
                    )
                    break

    def check_e2e_signals(self, message: Message) -> set[str]:
        """E2E layout by :func:`e2e_layout`; every message must be protected. Returns the names."""
        names = {signal.name for signal in message.signals} & {
            crc_signal_name(message),
            counter_signal_name(message),
        }
        try:
            layout = e2e_layout(message)
        except E2ELayoutError as exc:
            self.add(message.name, exc.signal_name, str(exc))
            return names
        if layout is None:
            for what, sig_name, rule in (
                ("CRC", crc_signal_name(message), _CRC_RULE),
                ("counter", counter_signal_name(message), _COUNTER_RULE),
            ):
                self.add(
                    message.name,
                    None,
                    f'missing E2E {what} signal "{sig_name}" ({rule}; docs/ARCHITECTURE.md)',
                )
        return names

    def check_data_id(self, message: Message) -> int | None:
        if _message_attribute(message, E2E_DATA_ID_ATTRIBUTE) is None:
            self.add(
                message.name,
                None,
                f'has no "{E2E_DATA_ID_ATTRIBUTE}" attribute; the Data ID defaults to '
                f"frame_id & 0xFFFF = {message.frame_id & E2E_DATA_ID_MAX}",
                "warning",
            )
        try:
            return e2e_data_id(message)
        except DbcError as exc:
            self.add(message.name, None, str(exc))
            return None

    # ----------------------------------------------------------------- signal

    def check_signal(self, message: Message, signal: Signal, *, is_e2e: bool) -> None:
        mname, sname = message.name, signal.name
        physical = not is_e2e and not signal.choices and signal.length > 1
        if signal.scale == 0:
            self.add(mname, sname, "Expected a non-zero scale, but got 0.")
            return
        if physical:
            if not signal.unit:
                self.add(mname, sname, "has no unit")
            if signal.minimum is None:
                self.add(mname, sname, "has no minimum")
            if signal.maximum is None:
                self.add(mname, sname, "has no maximum")
        minimum, maximum = signal.minimum, signal.maximum
        if minimum is not None and maximum is not None:
            unset = minimum == 0 and maximum == 0  # DBC "[0|0]": no range given
            if minimum >= maximum and (physical or not unset):
                self.add(
                    mname,
                    sname,
                    f"Expected minimum less than maximum, but got minimum {_fmt(minimum)} "
                    f"and maximum {_fmt(maximum)}.",
                )
        if not signal.is_float:
            self.check_representable(message, signal)
        if not signal.receivers:
            self.add(mname, sname, "has no receivers", "warning")
        for receiver in signal.receivers:
            if receiver not in self.nodes:
                self.add(
                    mname,
                    sname,
                    f'Expected receiver to be a node of BU_ {self.node_list}, but got "{receiver}".',
                )
        if not signal.comment:
            self.add(mname, sname, "has no comment (CM_ SG_)", "warning")

    def check_representable(self, message: Message, signal: Signal) -> None:
        raw_lo, raw_hi = _raw_range(signal)
        ends = (raw_lo * signal.scale + signal.offset, raw_hi * signal.scale + signal.offset)
        lowest, highest = min(ends), max(ends)
        tolerance = abs(signal.scale) * 1e-6
        if signal.minimum is not None and signal.minimum < lowest - tolerance:
            self.add(
                message.name,
                signal.name,
                f"Expected minimum greater than or equal to {_fmt(lowest)} (lowest value of "
                f"{_raw_description(signal)}), but got {_fmt(signal.minimum)}.",
            )
        if signal.maximum is not None and signal.maximum > highest + tolerance:
            self.add(
                message.name,
                signal.name,
                f"Expected maximum less than or equal to {_fmt(highest)} (highest value of "
                f"{_raw_description(signal)}), but got {_fmt(signal.maximum)}.",
            )
        for raw, label in (signal.choices or {}).items():
            value = int(raw)
            if not raw_lo <= value <= raw_hi:
                self.add(
                    message.name,
                    signal.name,
                    f'Expected choice "{label}" raw value from {raw_lo} to {raw_hi} '
                    f"({signal.length}-bit), but got {value}.",
                )


def check_dbc(path_or_db: str | Path | Database, *, file: str | None = None) -> list[Problem]:
    """Check a DBC (a path, loaded strictly, or a Database) for rig use.

    Returns the problems found, errors and warnings (``Problem.severity``); a
    path that cannot be loaded raises DbcError. ``file`` names the source in the
    problems (defaults to the path, or ``<database>``).
    """
    if isinstance(path_or_db, Database):
        database = path_or_db
        name = file if file is not None else "<database>"
    else:
        database = load_dbc(path_or_db)
        name = file if file is not None else str(path_or_db)
    return _Checker(database, name).run()
