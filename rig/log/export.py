"""Export a run log: decoded signals to CSV, frames to candump ``-L`` or Vector ASC.

CSV (``export_csv``)
    Default is the *long/tidy* layout, one row per signal value::

        log_time_ns,time_s,message,signal,value
        1700000000001000000,1700000000.001000000,EngineData,EngineData_Speed,1520.5

    It holds any mix of messages in one file, loads straight into pandas/polars
    (``pivot`` gives the wide view) and never needs to know the columns in advance.
    ``wide=True`` writes one row per message instance with a column per signal: into
    ``OUT/<Message>.csv`` per message when ``OUT`` is a directory (the default when
    ``OUT`` is an existing directory), or into one file with a ``message`` column and
    the union of the signal columns. Columns come from each message's schema; empty
    cells are missing or non-finite values.

candump (``export_candump``)
    ``candump -L`` lines, rx and tx merged in time order, no direction marker (like
    candump): ``(1700000000.123456) can0 123#DEADBEEF``; 3 hex digits for 11-bit ids,
    8 for 29-bit ids; remote ``123#R`` (``123#R4`` with a DLC); CAN FD
    ``123##<flags>DATA`` with flags BRS=1, ESI=2; error frames as
    ``CAN_ERR_FLAG | class`` in 8 hex digits followed by the 8 error data bytes,
    e.g. ``20000080#0000000000000000``. Times are the log's integer ns, truncated to µs.
    The interface of a frame is its role (the bus name the rig stored with it; ``can0``
    when none was stored), so ``canplayer vcan0=plant`` maps it; ``channels`` maps roles to
    interface names instead (``{"plant": "vcan0", "ecu": "vcan1"}``; a name is 1..15
    characters without ``/``, ``:`` or whitespace, as Linux names interfaces).

ASC (``export_asc``)
    Vector ASC via python-can's :class:`can.ASCWriter` (``base hex  timestamps
    absolute``, times relative to the first frame, ``date`` = first frame's local
    time); ``can.ASCReader`` reads it back. ASC keeps no error-frame data, and an
    empty CAN FD frame reads back as remote frame (ASC convention). ASC numbers its
    channels: ``channels`` maps roles to channel numbers (``{"plant": "1", "ecu": "2"}``,
    integers >= 1); without it the log's roles are numbered 1, 2, ... in sorted order. The
    mapping is written into the file as a comment line after the header
    (``// rig roles: channel 1 = ecu, channel 2 = plant``; ASC readers skip ``//`` lines) and
    handed back in ``channels_used``.

Channel maps (candump and ASC) are checked before anything is written: every role of the
exported frames needs an entry, and every entry must name a role of the log (one-line
LogError listing the log's roles otherwise). This reads the log's frames twice.

``messages`` selects DBC messages by name: the signal channels for CSV, frames whose
stored ``message`` field (the DBC message name the rig logged with the frame) matches for
candump/ASC. Log times are taken as Unix-epoch ns.

:func:`export_log` picks the format by name and refuses to overwrite the log it reads;
:func:`default_output` is the file it writes when no output is given. Everything here
reads the log through :mod:`rig.log.reader`'s public functions.
"""

from __future__ import annotations

import contextlib
import csv
import itertools
import json
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import IO, Any, TextIO

from rig.errors import LogError
from rig.log.reader import (
    LoggedFrame,
    Problems,
    iter_logged_frames,
    iter_messages,
    read_channels,
)
from rig.log.schemas import TOPIC_SIGNALS_PREFIX

PathLike = str | Path

CAN_ERR_FLAG = 0x20000000
CANFD_BRS = 0x01
CANFD_ESI = 0x02
FORMATS = ("csv", "candump", "asc")
_SUFFIX = {"csv": ".csv", "candump": ".log", "asc": ".asc"}
#: longest Linux network interface name (IFNAMSIZ 16 with its NUL byte)
MAX_INTERFACE_NAME = 15
#: the interface of a frame that has no role stored (candump's default)
DEFAULT_INTERFACE = "can0"


@dataclass(slots=True)
class ExportPosition:
    """How far an export has read, for a progress display in another thread: the exporter only
    stores ``records`` (messages or frames read so far) and ``log_time_ns`` (the log time of the
    last one [ns since the Unix epoch]; 0 before the first) as it goes. A channel map's first
    pass over the frames is not counted."""

    records: int = 0
    log_time_ns: int = 0


def _time_s(ns: int) -> str:
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


@contextlib.contextmanager
def _text_out(out: PathLike | TextIO) -> Iterator[TextIO]:
    if not isinstance(out, str | Path):
        yield out
        return
    try:
        f = open(out, "w", newline="", encoding="utf-8")  # noqa: SIM115
    except OSError as exc:
        raise LogError(f"{out}: cannot write export: {exc.strerror or exc}") from None
    try:
        yield f
    except OSError as exc:
        raise LogError(f"{out}: cannot write export: {exc.strerror or exc}") from None
    finally:
        f.close()


def _signal_schemas(path: PathLike) -> dict[str, list[str]]:
    """Message name -> signal names (schema order) of every ``/signals/*`` channel."""
    out: dict[str, list[str]] = {}
    for ch in read_channels(path):
        if not ch.topic.startswith(TOPIC_SIGNALS_PREFIX):
            continue
        names: list[str] = []
        if ch.schema:
            try:
                props = json.loads(ch.schema).get("properties", {})
                names = [str(k) for k in props]
            except (ValueError, AttributeError):
                names = []
        out[ch.topic[len(TOPIC_SIGNALS_PREFIX) :]] = names
    return out


def _select(path: PathLike, messages: Iterable[str] | None) -> dict[str, list[str]]:
    available = _signal_schemas(path)
    if messages is None:
        return available
    chosen: dict[str, list[str]] = {}
    for name in messages:
        if name not in available:
            listed = ", ".join(sorted(available)) or "none"
            raise LogError(
                f"{path}: no signals of message {name!r} in the log (available: {listed})"
            )
        chosen[name] = available[name]
    return chosen


def export_csv(
    path: PathLike,
    out: PathLike | TextIO,
    *,
    messages: Iterable[str] | None = None,
    wide: bool | None = None,
    problems: Problems = None,
    position: ExportPosition | None = None,
) -> int:
    """Write decoded signals as CSV; returns the number of data rows written.

    ``wide=None`` means wide when ``out`` is an existing directory, else long/tidy.
    ``position`` gets the messages read and the last one's log time as the export goes.
    """
    at = position if position is not None else ExportPosition()
    selected = _select(path, messages)
    topics = [TOPIC_SIGNALS_PREFIX + m for m in selected]
    out_dir = Path(out) if isinstance(out, str | Path) and Path(out).is_dir() else None
    if wide is None:
        wide = out_dir is not None
    if out_dir is not None:
        if not wide:
            raise LogError(f"{out}: is a directory; the long CSV layout needs a file")
        return _export_wide_dir(path, out_dir, selected, problems, at)
    rows = 0
    with _text_out(out) as f:
        w = csv.writer(f, lineterminator="\n")
        prefix = len(TOPIC_SIGNALS_PREFIX)
        if not wide:
            w.writerow(["log_time_ns", "time_s", "message", "signal", "value"])
            for topic, log_time, values in iter_messages(path, topics, problems=problems):
                at.records += 1
                at.log_time_ns = log_time
                t_s = _time_s(log_time)
                message = topic[prefix:]
                for name, value in values.items():
                    w.writerow([log_time, t_s, message, name, _cell(value)])
                    rows += 1
            return rows
        columns: list[str] = []
        for names in selected.values():
            columns.extend(n for n in names if n not in columns)
        w.writerow(["log_time_ns", "time_s", "message", *columns])
        dropped: list[str] = []
        for topic, log_time, values in iter_messages(path, topics, problems=problems):
            at.records += 1
            at.log_time_ns = log_time
            message = topic[prefix:]
            row = [str(log_time), _time_s(log_time), message]
            row.extend(_cell(values.get(c)) for c in columns)
            for key in values:
                if key not in columns and f"{message}.{key}" not in dropped:
                    dropped.append(f"{message}.{key}")
            w.writerow(row)
            rows += 1
    _dropped(path, dropped, problems)
    return rows


def _dropped(path: PathLike, dropped: list[str], problems: Problems) -> None:
    if not dropped:
        return
    text = f"{path}: signal(s) {', '.join(dropped)} not in their message schema; left out of the wide CSV"
    if problems is None:
        raise LogError(text)
    problems.append(text)


def _export_wide_dir(
    path: PathLike, out: Path, selected: dict[str, list[str]], problems: Problems,
    at: ExportPosition,
) -> int:
    files: dict[str, tuple[IO[str], Any, list[str]]] = {}
    rows = 0
    dropped: list[str] = []
    try:
        for message, columns in selected.items():
            target = out / f"{message}.csv"
            try:
                handle: IO[str] = open(target, "w", newline="", encoding="utf-8")  # noqa: SIM115
            except OSError as exc:
                raise LogError(f"{target}: cannot write export: {exc.strerror or exc}") from None
            w = csv.writer(handle, lineterminator="\n")
            w.writerow(["log_time_ns", "time_s", *columns])
            files[TOPIC_SIGNALS_PREFIX + message] = (handle, w, columns)
        for topic, log_time, values in iter_messages(path, list(files), problems=problems):
            at.records += 1
            at.log_time_ns = log_time
            _f, w, columns = files[topic]
            w.writerow([log_time, _time_s(log_time), *(_cell(values.get(c)) for c in columns)])
            rows += 1
            for key in values:
                name = f"{topic[len(TOPIC_SIGNALS_PREFIX) :]}.{key}"
                if key not in columns and name not in dropped:
                    dropped.append(name)
    except OSError as exc:
        raise LogError(f"{out}: cannot write export: {exc.strerror or exc}") from None
    finally:
        for opened, _w, _c in files.values():
            opened.close()
    _dropped(path, dropped, problems)
    return rows


def _frames(
    path: PathLike, messages: Iterable[str] | None, problems: Problems
) -> Iterator[LoggedFrame]:
    """The frames of the selected messages (all when None), read lazily; a selected
    message without any frame is reported after the last one (LogError or ``problems``).
    A missing or non-MCAP log raises here, before any output is created."""
    wanted = None if messages is None else list(dict.fromkeys(messages))
    frames = iter_logged_frames(path, messages=wanted, problems=problems)
    return frames if wanted is None else _checked(path, frames, wanted, problems)


def _checked(
    path: PathLike, frames: Iterator[LoggedFrame], wanted: list[str], problems: Problems
) -> Iterator[LoggedFrame]:
    seen: set[str] = set()
    for frame in frames:
        seen.add(frame.message)
        yield frame
    missing = [name for name in wanted if name not in seen]
    if missing:
        text = (
            f"{path}: no frames of message(s) {', '.join(map(repr, missing))} in the log "
            "(frames carry the DBC message name the rig logged with them)"
        )
        if problems is None:
            raise LogError(text)
        problems.append(text)


def _shown(role: str) -> str:
    """A role name for a message or a file comment (never a line break)."""
    return role if role and role.isprintable() else repr(role)


def _roles(path: PathLike, messages: Iterable[str] | None) -> tuple[list[str], list[str]]:
    """(roles of every frame of the log, roles of the frames exported), each sorted; a first
    pass over the frames (its problems are the export's own and reported by it)."""
    wanted = None if messages is None else set(messages)
    every: set[str] = set()
    exported: set[str] = set()
    frames = iter_logged_frames(path, problems=[])
    try:
        for frame in frames:
            every.add(frame.channel)
            if wanted is None or frame.message in wanted:
                exported.add(frame.channel)
    finally:
        frames.close()
    return sorted(every), sorted(exported)


def check_interface(name: str, role: str) -> str:
    """``name`` if it can be a Linux network interface name (1..15 characters, printable, no
    ``/``, ``:`` or whitespace, not ``.``/``..``); else one-line LogError naming the role."""
    bad = next((c for c in name if c in "/:" or c.isspace() or not c.isprintable()), None)
    if not 1 <= len(name) <= MAX_INTERFACE_NAME or bad is not None or name in (".", ".."):
        why = (
            f"has {len(name)} characters" if not 1 <= len(name) <= MAX_INTERFACE_NAME
            else f"contains {bad!r}" if bad is not None else "is not a name"
        )
        raise LogError(
            f"channel map: interface {name!r} for role {_shown(role)} {why}; an interface name "
            f"is 1..{MAX_INTERFACE_NAME} characters without '/', ':' or whitespace"
        )
    return name


def check_asc_channel(value: str, role: str) -> int:
    """``value`` as an ASC channel number (an integer >= 1); else one-line LogError."""
    text = value.strip()
    if not text.isdigit() or int(text) < 1:
        raise LogError(
            f"channel map: ASC channel {value!r} for role {_shown(role)} is not an integer "
            ">= 1"
        )
    return int(text)


def _channel_map(
    path: PathLike, fmt: str, channels: Mapping[str, str] | None, messages: Iterable[str] | None
) -> dict[str, str] | None:
    """Role -> interface (candump) or ASC channel number (as text) of every exported role,
    checked against the log; None for candump without a map (each frame's role is its
    interface). ASC's default numbers all roles of the log (a role keeps its number whatever
    ``messages`` selects)."""
    if fmt == "candump" and channels is None:
        return None
    every, exported = _roles(path, messages)
    listed = ", ".join(_shown(r) for r in every) or "none"
    if channels is None:
        numbers = {role: str(i) for i, role in enumerate(every, start=1)}
        return {role: numbers[role] for role in exported}
    unknown = [r for r in channels if r not in every]
    if unknown:
        raise LogError(
            f"{path}: channel map names role(s) {', '.join(map(_shown, unknown))} that no frame "
            f"of the log has (the log's roles: {listed})"
        )
    missing = [r for r in exported if r not in channels]
    if missing:
        raise LogError(
            f"{path}: channel map has no entry for role(s) {', '.join(map(_shown, missing))} "
            f"(the log's roles: {listed}); map every role"
        )
    checked = {
        role: check_interface(value, role) if fmt == "candump"
        else str(check_asc_channel(value, role))
        for role, value in channels.items()
    }
    return {role: checked[role] for role in exported}


def _mapped(path: PathLike, mapping: Mapping[str, str], role: str) -> str:
    found = mapping.get(role)
    if found is None:  # the first pass saw no frame of that role: the log changed meanwhile
        raise LogError(f"{path}: a frame of role {_shown(role)} that the first pass did not see")
    return found


def asc_channel_text(mapping: Mapping[str, str]) -> str:
    """``channel 1 = ecu, channel 2 = plant`` (by channel number, then role)."""
    pairs = sorted(mapping.items(), key=lambda rv: (int(rv[1]), rv[0]))
    return ", ".join(f"channel {number} = {_shown(role)}" for role, number in pairs)


def candump_line(frame: LoggedFrame, interface: str | None = None) -> str:
    """One ``candump -L`` line (without newline) for a logged frame, on ``interface``
    (default: the frame's role, ``can0`` when it has none)."""
    t = frame.log_time_ns
    stamp = f"({t // 1_000_000_000:010d}.{t // 1000 % 1_000_000:06d})"
    ident = frame.arbitration_id
    if frame.is_error_frame:
        head = f"{CAN_ERR_FLAG | (ident & 0x1FFFFFFF):08X}#"
    elif frame.is_extended_id:
        head = f"{ident:08X}#"
    else:
        head = f"{ident:03X}#"
    if frame.is_remote_frame and not frame.is_error_frame:
        dlc = frame.dlc
        body = "R" + (f"{dlc:X}" if 0 < dlc <= 8 else "")
    elif frame.is_fd:
        flags = (CANFD_BRS if frame.bitrate_switch else 0) | (
            CANFD_ESI if frame.error_state_indicator else 0
        )
        body = f"#{flags:X}{frame.data.hex().upper()}"
    else:
        body = frame.data.hex().upper()
    return f"{stamp} {interface or frame.channel or DEFAULT_INTERFACE} {head}{body}"


def export_candump(
    path: PathLike,
    out: PathLike | TextIO,
    *,
    messages: Iterable[str] | None = None,
    problems: Problems = None,
    channels: Mapping[str, str] | None = None,
    channels_used: dict[str, str] | None = None,
    position: ExportPosition | None = None,
) -> int:
    """Write rx and tx frames in ``candump -L`` format, time ordered; returns frames.

    ``channels`` maps roles to interface names (default: each frame's role is its
    interface); ``channels_used`` (a dict) is filled with the role -> interface mapping of
    the frames written; ``position`` gets the frames read and the last one's log time."""
    at = position if position is not None else ExportPosition()
    mapping = _channel_map(path, "candump", channels, messages)
    frames = _frames(path, messages, problems)
    n = 0
    used: dict[str, str] = {}
    with _text_out(out) as f:
        for frame in frames:
            at.records += 1
            at.log_time_ns = frame.log_time_ns
            interface = (
                _mapped(path, mapping, frame.channel) if mapping is not None
                else frame.channel or DEFAULT_INTERFACE
            )
            used[frame.channel] = interface
            f.write(candump_line(frame, interface) + "\n")
            n += 1
    if channels_used is not None:
        channels_used.update(sorted(used.items()))
    return n


def export_asc(
    path: PathLike,
    out: PathLike | TextIO,
    *,
    messages: Iterable[str] | None = None,
    problems: Problems = None,
    channels: Mapping[str, str] | None = None,
    channels_used: dict[str, str] | None = None,
    position: ExportPosition | None = None,
) -> int:
    """Write rx and tx frames as a Vector ASC log (python-can ASCWriter); returns frames.

    ``channels`` maps roles to ASC channel numbers (text, integers >= 1); default: the log's
    roles numbered 1, 2, ... in sorted order. ``channels_used`` (a dict) is filled with the
    role -> channel number mapping (also written into the file as a ``//`` comment);
    ``position`` gets the frames read and the last one's log time."""
    at = position if position is not None else ExportPosition()
    import can

    mapping = _channel_map(path, "asc", channels, messages) or {}
    frames = _frames(path, messages, problems)
    first = next(frames, None)

    start = datetime.fromtimestamp(first.log_time_ns / 1e9) if first is not None else datetime.now()

    class _RunASCWriter(can.ASCWriter):
        """ASCWriter whose ``date`` line is the run start, not the export time."""

        def _format_header_datetime(self, dt: datetime) -> str:
            result: str = super()._format_header_datetime(start)
            return result

    n = 0
    with _text_out(out) as f:
        writer = _RunASCWriter(f)
        if mapping:
            f.write(f"// rig roles: {asc_channel_text(mapping)}\n")
        try:
            for frame in itertools.chain([] if first is None else [first], frames):
                at.records += 1
                at.log_time_ns = frame.log_time_ns
                msg = frame.to_can_message()
                msg.channel = int(_mapped(path, mapping, frame.channel)) - 1  # ASCWriter adds 1
                writer.on_message_received(msg)
                n += 1
        finally:
            if not f.closed:
                f.write("End TriggerBlock\n")
                f.flush()
    if channels_used is not None:
        channels_used.update(mapping)
    return n


def default_output(path: PathLike, fmt: str) -> Path:
    """Where ``rig log export`` writes by default: the log's path with the format's suffix
    (``.csv``, ``.log``, ``.asc``)."""
    suffix = _SUFFIX.get(fmt)
    if suffix is None:
        raise LogError(f"{path}: export format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    p = Path(path)
    return p.with_suffix(suffix) if p.suffix else p.with_name(p.name + suffix)


def export_log(
    path: PathLike,
    out: PathLike | TextIO,
    fmt: str,
    *,
    messages: Iterable[str] | None = None,
    problems: Problems = None,
    channels: Mapping[str, str] | None = None,
    channels_used: dict[str, str] | None = None,
    position: ExportPosition | None = None,
) -> int:
    """Export the log in format ``fmt`` (one of :data:`FORMATS`) to ``out``; returns the
    rows (CSV) or frames written. ``channels`` maps roles to candump interfaces or ASC
    channel numbers (CSV has none: LogError); ``channels_used`` gets the mapping used;
    ``position`` (:class:`ExportPosition`) how far the export has read, as it goes.
    Raises LogError for an unknown format or when ``out`` is the log itself."""
    if fmt not in FORMATS:
        raise LogError(f"{path}: export format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if isinstance(out, str | Path) and Path(out).resolve() == Path(path).resolve():
        raise LogError(f"{path}: output would overwrite the log")
    if fmt == "csv":
        if channels is not None:
            raise LogError(
                f"{path}: a channel map is for the frame exports (candump, asc); csv has no "
                "channels"
            )
        return export_csv(path, out, messages=messages, problems=problems, position=position)
    if fmt == "candump":
        return export_candump(path, out, messages=messages, problems=problems,
                              channels=channels, channels_used=channels_used, position=position)
    return export_asc(path, out, messages=messages, problems=problems, channels=channels,
                      channels_used=channels_used, position=position)


__all__ = [
    "DEFAULT_INTERFACE",
    "FORMATS",
    "MAX_INTERFACE_NAME",
    "ExportPosition",
    "asc_channel_text",
    "candump_line",
    "check_asc_channel",
    "check_interface",
    "default_output",
    "export_asc",
    "export_candump",
    "export_csv",
    "export_log",
]
