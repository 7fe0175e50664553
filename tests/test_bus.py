"""rig.bus: spec parsing, virtual buses, drain, close, filters, the udp_multicast guard."""

from __future__ import annotations

import time
from typing import Any

import can
import pytest

from rig import netns
from rig.bus import (
    INTERFACE_ALIASES,
    SOCKETCAN_FILTER_MAX,
    BusSpec,
    FrameFilter,
    RigBus,
    filters_for,
    known_interfaces,
    open_bus,
    parse_bus_spec,
    register_alias,
)
from rig.errors import BusError


def one_line(exc: pytest.ExceptionInfo[BaseException]) -> str:
    text = str(exc.value)
    assert "\n" not in text and text.strip() == text and text
    return text


# -- spec parsing ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("virtual:demo", BusSpec("virtual", "demo", {})),
        ("socketcan:vcan0", BusSpec("socketcan", "vcan0", {})),
        ("pcan:PCAN_USBBUS1 bitrate=500000", BusSpec("pcan", "PCAN_USBBUS1", {"bitrate": 500000})),
        ("socketcan:vcan0 fd=true", BusSpec("socketcan", "vcan0", {"fd": True})),
        (
            "kvaser:0 bitrate=500000 data_bitrate=2000000 fd=true",
            BusSpec("kvaser", 0, {"bitrate": 500000, "data_bitrate": 2000000, "fd": True}),
        ),
        ("udp_multicast:239.74.163.2", BusSpec("udp_multicast", "239.74.163.2", {})),
        (
            "udp_multicast:ff15:7079:7468:6f6e:6465:6d6f:6d63:6173 port=43114",
            BusSpec("udp_multicast", "ff15:7079:7468:6f6e:6465:6d6f:6d63:6173", {"port": 43114}),
        ),
        ("virtual", BusSpec("virtual", None, {})),
        ("  virtual:demo   fd=False  ", BusSpec("virtual", "demo", {"fd": False})),
        ("vcan:vcan0", BusSpec("socketcan", "vcan0", {})),
    ],
)
def test_parse_spec_strings(text: str, expected: BusSpec) -> None:
    assert parse_bus_spec(text) == expected


def test_parse_typed_options() -> None:
    spec = parse_bus_spec(
        "virtual:x i=-12 h=0x7FF f=1.5 e=2e3 t=TRUE b=false s=abc q=\"500\" sq='a b' p=PCAN_1"
    )
    assert spec.options == {
        "i": -12,
        "h": 0x7FF,
        "f": 1.5,
        "e": 2000.0,
        "t": True,
        "b": False,
        "s": "abc",
        "q": "500",
        "sq": "a b",
        "p": "PCAN_1",
    }
    for key in ("i", "h"):
        assert type(spec.options[key]) is int
    assert type(spec.options["f"]) is float and type(spec.options["t"]) is bool


def test_parse_mapping_and_passthrough() -> None:
    doc = {"interface": "pcan", "channel": "PCAN_USBBUS1", "bitrate": 500000, "fd": True}
    spec = parse_bus_spec(doc)
    assert spec == BusSpec("pcan", "PCAN_USBBUS1", {"bitrate": 500000, "fd": True})
    assert parse_bus_spec(spec) is spec
    assert parse_bus_spec({"interface": "kvaser", "channel": 1}).channel == 1
    assert parse_bus_spec({"interface": "kvaser", "channel": "1"}).channel == 1
    assert parse_bus_spec({"interface": "virtual"}).channel is None


def test_spec_str_round_trips() -> None:
    for text in (
        "kvaser:0 bitrate=500000 data_bitrate=2000000 fd=true",
        'virtual:x name="500" f=1.5 s=abc',
        "udp_multicast:239.74.163.2",
    ):
        spec = parse_bus_spec(text)
        assert str(spec) == text
        assert parse_bus_spec(str(spec)) == spec


def test_unknown_interface_lists_known_ones() -> None:
    with pytest.raises(BusError) as exc:
        parse_bus_spec("nosuchcan:0 bitrate=500000")
    text = one_line(exc)
    assert '"nosuchcan"' in text
    for name in ("virtual", "socketcan", "pcan", "kvaser", "udp_multicast"):
        assert name in text
    assert set(can.interfaces.VALID_INTERFACES) <= set(known_interfaces())


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        ("virtual:x bitrate", '"bitrate"'),
        ("virtual:x bitrate=", '"bitrate="'),
        ("virtual:x =3", '"=3"'),
        ("virtual:x 1a=3", '"1a=3"'),
        ('virtual:x a="b', '"a="b"'),
        ("virtual:x a=1 a=2", 'Duplicate option "a"'),
        ("virtual:x channel=3", '"channel"'),
        ("virtual:x can_filters=3", '"can_filters"'),
        ("", "empty"),
        (":x", "interface name"),
        ("virtual:", "channel"),
    ],
)
def test_malformed_specs_one_line(spec: str, needle: str) -> None:
    with pytest.raises(BusError) as exc:
        parse_bus_spec(spec)
    assert needle in one_line(exc)


@pytest.mark.parametrize(
    "spec",
    [
        {"channel": "x"},
        {"interface": 3},
        {"interface": "virtual", "channel": 1.5},
        {"interface": "virtual", "channel": True},
        {"interface": "virtual", "channel": "x", "bad key": 1},
        {"interface": "virtual", "can_filters": []},
        {"interface": "nosuchcan"},
    ],
)
def test_malformed_mappings_one_line(spec: dict[str, Any]) -> None:
    with pytest.raises(BusError) as exc:
        parse_bus_spec(spec)
    one_line(exc)


def test_not_a_spec() -> None:
    with pytest.raises(BusError) as exc:
        parse_bus_spec(42)  # type: ignore[arg-type]
    assert "int 42" in one_line(exc)


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        ("virtual:x bitrate=500000=x", 'Malformed option "bitrate=500000=x"'),
        ("virtual:x name=a=b", 'Malformed option "name=a=b"'),
        ("virtual:x receive_own_messages=maybe", 'option "receive_own_messages" to be true or false'),
        ("virtual:x fd=2", 'option "fd" to be true or false'),
        ("pcan:P bitrate=0", 'option "bitrate" to be an integer greater than or equal to 1'),
        ("pcan:P bitrate=-500000", 'but got "-500000"'),
        ("pcan:P bitrate=5e5", 'option "bitrate" to be an integer'),
        ("pcan:P bitrate=500k", 'but got "500k"'),
        ("kvaser:0 bitrate=500000 data_bitrate=fast", 'option "data_bitrate"'),
        ("udp_multicast:239.74.163.2 port=70000", 'option "port" to be an integer in 1..65535'),
        ({"interface": "pcan", "bitrate": True}, 'option "bitrate" to be an integer'),
        ({"interface": "pcan", "bitrate": 500000.0}, "but got 500000.0"),
        ({"interface": "pcan", "bitrate": "500000"}, 'but got "500000"'),
        ({"interface": "pcan", "fd": "maybe"}, 'option "fd" to be true or false'),
        ({"interface": "pcan", "fd": 2}, 'option "fd" to be true or false'),
    ],
)
def test_known_options_are_typed_strictly(spec: str | dict[str, Any], needle: str) -> None:
    with pytest.raises(BusError) as exc:
        parse_bus_spec(spec)
    text = one_line(exc)
    assert needle in text and "bus spec" in text


@pytest.mark.parametrize(
    ("spec", "options"),
    [
        ("virtual:x receive_own_messages=yes fd=0", {"receive_own_messages": True, "fd": False}),
        ("virtual:x receive_own_messages=No fd=1", {"receive_own_messages": False, "fd": True}),
        ("pcan:P bitrate=0x7A120", {"bitrate": 500000}),
        ('pcan:P bitrate="250000"', {"bitrate": 250000}),
        ("vector:0 app_name=123", {"app_name": "123"}),
        ("virtual:x name='a=b'", {"name": "a=b"}),
        ({"interface": "pcan", "fd": "yes", "bitrate": 500000}, {"fd": True, "bitrate": 500000}),
        ({"interface": "pcan", "fd": 1}, {"fd": True}),
        ({"interface": "pcan", "custom": "500"}, {"custom": "500"}),  # unknown: as YAML gave it
    ],
)
def test_known_options_typed_values(spec: str | dict[str, Any], options: dict[str, Any]) -> None:
    got = parse_bus_spec(spec).options
    assert got == options
    assert [type(v) for v in got.values()] == [type(v) for v in options.values()]


def test_receive_own_messages_maybe_is_not_true() -> None:
    # before strict typing, "maybe" reached open_bus as a string and bool("maybe") is True
    with pytest.raises(BusError):
        open_bus("virtual:rigtest_maybe receive_own_messages=maybe")
    with open_bus("virtual:rigtest_maybe receive_own_messages=no") as a, open_bus("virtual:rigtest_maybe") as b:
        a.send(can.Message(arbitration_id=0x10, is_extended_id=False, data=b"\x01"))
        assert a.recv(0.05) is None  # no echo of its own frame
        assert b.recv(1.0) is not None


def test_register_alias() -> None:
    register_alias("rigtest_virt", "virtual")
    try:
        assert parse_bus_spec("rigtest_virt:a").interface == "virtual"
        assert "rigtest_virt" in known_interfaces()
    finally:
        del INTERFACE_ALIASES["rigtest_virt"]
    with pytest.raises(BusError) as exc:
        register_alias("x", "nosuchcan")
    assert "nosuchcan" in one_line(exc)


# -- virtual buses -----------------------------------------------------------------------------


def frame(ident: int, data: bytes = b"\x01\x02", *, extended: bool = False) -> can.Message:
    return can.Message(arbitration_id=ident, data=data, is_extended_id=extended)


def test_virtual_buses_exchange_frames(virtual_channel: str) -> None:
    with open_bus(f"virtual:{virtual_channel}") as a, open_bus(f"virtual:{virtual_channel}") as b:
        assert isinstance(a, RigBus)
        assert a.interface == "virtual" and a.spec.channel == virtual_channel
        assert virtual_channel in a.channel_info
        assert a.state is can.BusState.ACTIVE
        assert not a.is_fd and not a.kernel_filtering
        a.send(frame(0x123, b"\xaa\xbb"))
        got = b.recv(1.0)
        assert got is not None and got.arbitration_id == 0x123 and bytes(got.data) == b"\xaa\xbb"
        assert a.recv() is None  # own frames are not received by default
        b.send(frame(0x1ABCDE, b"", extended=True))
        back = a.recv(1.0)
        assert back is not None and back.is_extended_id and back.arbitration_id == 0x1ABCDE


def test_other_channels_are_isolated(virtual_channel: str) -> None:
    with open_bus(f"virtual:{virtual_channel}") as a, open_bus(f"virtual:{virtual_channel}-2") as b:
        a.send(frame(1))
        assert b.recv(0.05) is None


def test_receive_own_messages(virtual_channel: str) -> None:
    with open_bus(f"virtual:{virtual_channel}", receive_own_messages=True) as a:
        a.send(frame(0x10))
        own = a.recv(1.0)
        assert own is not None and own.arbitration_id == 0x10 and not own.is_rx


def test_fd_frames(virtual_channel: str) -> None:
    with (
        open_bus(f"virtual:{virtual_channel} fd=true") as a,
        open_bus(f"virtual:{virtual_channel}", fd=True) as b,
        open_bus(f"virtual:{virtual_channel}") as classic,
    ):
        assert a.is_fd and b.is_fd and not classic.is_fd
        fd_frame = can.Message(
            arbitration_id=0x321, data=bytes(range(64)), is_fd=True, bitrate_switch=True
        )
        a.send(fd_frame)
        got = b.recv(1.0)
        assert got is not None and got.is_fd and bytes(got.data) == bytes(range(64))
        assert classic.recv(0.05) is None  # a classical bus does not take FD frames
        with pytest.raises(BusError) as exc:
            classic.send(fd_frame)
        text = one_line(exc)
        assert "0x321" in text and "virtual" in text and "fd=true" in text


def test_recv_timeout_and_default_non_blocking(virtual_channel: str) -> None:
    with open_bus(f"virtual:{virtual_channel}") as a:
        start = time.monotonic()
        assert a.recv() is None
        assert time.monotonic() - start < 0.05
        start = time.monotonic()
        assert a.recv(0.1) is None
        assert 0.09 <= time.monotonic() - start < 1.0


def test_drain_everything_queued(virtual_channel: str) -> None:
    with open_bus(f"virtual:{virtual_channel}") as a, open_bus(f"virtual:{virtual_channel}") as b:
        assert b.drain() == []
        for i in range(250):
            a.send(frame(i & 0x7FF, i.to_bytes(2, "big")))
        start = time.monotonic()
        got = b.drain()
        assert time.monotonic() - start < 0.5
        assert [int.from_bytes(m.data, "big") for m in got] == list(range(250))
        assert b.drain() == []
        for i in range(10):
            a.send(frame(i))
        assert len(b.drain(max_frames=4)) == 4
        assert len(b.drain()) == 6
        assert b.drain(max_frames=0) == []
        with pytest.raises(BusError):
            b.drain(max_frames=-1)


def test_close_twice_and_context_manager(virtual_channel: str) -> None:
    bus = open_bus(f"virtual:{virtual_channel}")
    raw = bus.raw
    assert not bus.closed
    bus.close()
    bus.close()
    assert bus.closed and raw._is_shutdown
    raw.shutdown()  # python-can 4.x: BusABC.shutdown is idempotent too
    for action in (lambda: bus.send(frame(1)), bus.recv, bus.drain, lambda: bus.set_filters(None)):
        with pytest.raises(BusError) as exc:
            action()
        assert "closed" in one_line(exc)
    with open_bus(f"virtual:{virtual_channel}") as inner:
        pass
    assert inner.closed
    inner.close()
    assert "closed" in repr(inner)


def test_send_failure_is_one_line_bus_error(virtual_channel: str) -> None:
    with (
        open_bus(f"virtual:{virtual_channel}") as a,
        open_bus(f"virtual:{virtual_channel} rx_queue_size=1"),
    ):
        a.send(frame(0x42))
        with pytest.raises(BusError) as exc:
            a.send(frame(0x43), timeout=0.0)
        text = one_line(exc)
        assert "0x43" in text and f"virtual:{virtual_channel}" in text
        assert isinstance(exc.value.__cause__, can.CanError)


def test_open_unknown_interface() -> None:
    with pytest.raises(BusError) as exc:
        open_bus("nosuchcan:0")
    assert "nosuchcan" in one_line(exc)


def test_open_failure_names_spec_and_cause() -> None:
    # fails everywhere: no SocketCAN in this kernel, or no such device on a machine that has it
    with pytest.raises(BusError) as exc:
        open_bus("socketcan:rignothere0")
    text = one_line(exc)
    assert "socketcan:rignothere0" in text
    assert isinstance(exc.value, OSError)


# -- filters -----------------------------------------------------------------------------------


def test_filters_for_shape() -> None:
    assert filters_for([(0x123, False), (0x18FF50E5, True), (0x123, False)]) == [
        {"can_id": 0x123, "can_mask": 0x7FF, "extended": False},
        {"can_id": 0x18FF50E5, "can_mask": 0x1FFFFFFF, "extended": True},
    ]
    assert filters_for([]) == []


@pytest.mark.parametrize(
    "bad",
    [[(0x800, False)], [(0x20000000, True)], [(-1, False)], [(1, 1)], [("1", False)], [5]],
)
def test_filters_for_rejects_bad_ids(bad: list[Any]) -> None:
    with pytest.raises(BusError) as exc:
        filters_for(bad)
    one_line(exc)


def test_filters_pass_only_listed_ids(virtual_channel: str) -> None:
    wanted = [(0x100, False), (0x7FF, False), (0x000, False), (0x123, True), (0x1FFFFFFF, True)]
    sent: list[tuple[int, bool]] = []
    for ident in (0x000, 0x001, 0x100, 0x101, 0x123, 0x200, 0x7FF, 0x7FE):
        sent.append((ident, False))
    for ident in (0x100, 0x123, 0x1FFFFFFF, 0x1FFFFFFE, 0x7FF):
        sent.append((ident, True))
    with (
        open_bus(f"virtual:{virtual_channel}") as tx,
        open_bus(f"virtual:{virtual_channel}", can_filters=filters_for(wanted)) as rx,
    ):
        assert not rx.kernel_filtering  # the virtual bus filters in software
        for _ in range(3):  # interleaved rejected frames must not hide accepted ones
            for ident, extended in sent:
                tx.send(frame(ident, extended=extended))
        got = [(m.arbitration_id, m.is_extended_id) for m in rx.drain()]
        expected = [item for item in sent if item in wanted] * 3
        assert got == expected

        rx.set_filters([])  # empty: nothing passes
        for ident, extended in sent:
            tx.send(frame(ident, extended=extended))
        assert rx.drain() == []

        rx.set_filters(None)  # None: everything passes
        for ident, extended in sent:
            tx.send(frame(ident, extended=extended))
        assert len(rx.drain()) == len(sent)


def test_python_can_software_filtering_agrees(virtual_channel: str) -> None:
    """The filter dicts are plain python-can filters: BusABC applies them the same way."""
    wanted = [(0x10, False), (0x10, True)]
    raw_rx = can.Bus(interface="virtual", channel=virtual_channel, can_filters=filters_for(wanted))
    try:
        with open_bus(f"virtual:{virtual_channel}") as tx:
            for ident, extended in [
                (0x10, False),
                (0x11, False),
                (0x10, True),
                (0x7FF, False),
                (0x11, True),
            ]:
                tx.send(frame(ident, extended=extended))
            got = []
            while (msg := raw_rx.recv(0.05)) is not None:
                got.append((msg.arbitration_id, msg.is_extended_id))
        assert got == wanted
    finally:
        raw_rx.shutdown()


# mask filters, filters without "extended" (both kinds), exact ones, one matching no valid id
_MIXED_FILTERS: list[Any] = [
    {"can_id": 0x100, "can_mask": 0x700, "extended": False},
    {"can_id": 0x0055, "can_mask": 0x00FF},
    {"can_id": 0x18FF50E5, "can_mask": 0x1FFFFFFF, "extended": True},
    {"can_id": 0x7FF, "can_mask": 0x7FF, "extended": False},
    {"can_id": 0x900, "can_mask": 0x1FFFFFFF, "extended": False},
]
_MIXED_FRAMES = [
    *((ident, False) for ident in (0x000, 0x055, 0x100, 0x1FF, 0x200, 0x155, 0x7FF, 0x7FE, 0x100)),
    *((ident, True) for ident in (0x100, 0x055, 0x12345655, 0x18FF50E5, 0x18FF50E4, 0x7FF, 0x900)),
]


def _documented_match(filters: list[Any], ident: int, extended: bool) -> bool:
    """python-can's documented rule (BusABC.set_filters), written out independently."""
    return any(
        ident & f["can_mask"] == f["can_id"] & f["can_mask"]
        and ("extended" not in f or f["extended"] == extended)
        for f in filters
    )


@pytest.mark.parametrize(
    "filters", [_MIXED_FILTERS, filters_for([(0x55, False), (0x55, True), (0x7FF, False)])]
)
def test_frame_filter_follows_python_can_semantics(filters: list[Any]) -> None:
    rule = FrameFilter(filters)
    for ident, extended in _MIXED_FRAMES:
        msg = frame(ident, extended=extended)
        expected = _documented_match(filters, ident, extended)
        assert rule.matches(msg) is expected, (hex(ident), extended)
    # a standard frame carrying an id above 0x7FF (python-can lets one be made): as python-can says
    odd = can.Message(arbitration_id=0x855, is_extended_id=False, check=False)
    assert rule.matches(odd) is _documented_match(filters, 0x855, False)


def test_mask_filters_agree_with_python_can_bus(virtual_channel: str) -> None:
    """The same mask/kind filters through RigBus (filters in Python) and a plain python-can bus."""
    raw_rx = can.Bus(interface="virtual", channel=virtual_channel, can_filters=_MIXED_FILTERS)
    try:
        with (
            open_bus(f"virtual:{virtual_channel}") as tx,
            open_bus(f"virtual:{virtual_channel}", can_filters=_MIXED_FILTERS) as rx,
        ):
            assert not rx.kernel_filtering
            for ident, extended in _MIXED_FRAMES:
                tx.send(frame(ident, extended=extended))
            expected = []
            while (msg := raw_rx.recv(0.05)) is not None:  # python-can's own software filter
                expected.append((msg.arbitration_id, msg.is_extended_id))
            got = [(m.arbitration_id, m.is_extended_id) for m in rx.drain()]
        assert got == expected
        assert got == [item for item in _MIXED_FRAMES if _documented_match(_MIXED_FILTERS, *item)]
    finally:
        raw_rx.shutdown()


def test_non_blocking_recv_is_not_hidden_by_rejected_frames(virtual_channel: str) -> None:
    """python-can's BusABC.recv(0) gives None at the first rejected frame; RigBus.recv() does not."""
    with (
        open_bus(f"virtual:{virtual_channel}") as tx,
        open_bus(f"virtual:{virtual_channel}", can_filters=filters_for([(0x10, False)])) as rx,
    ):
        for ident in (0x11, 0x12, 0x13, 0x10, 0x14, 0x10):
            tx.send(frame(ident))
        first, second = rx.recv(), rx.recv()
        assert first is not None and second is not None
        assert (first.arbitration_id, second.arbitration_id) == (0x10, 0x10)
        assert rx.recv() is None


class _RecvOnlyBus(can.BusABC):
    """A backend with python-can's public surface only: recv() overridden, no _recv_internal."""

    def __init__(self, frames: list[can.Message]) -> None:
        self._frames = list(frames)
        self.channel_info = "recv-only test bus"
        super().__init__(channel="recv-only")

    def recv(self, timeout: float | None = None) -> can.Message | None:
        return self._frames.pop(0) if self._frames else None

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._frames.append(msg)


def test_recv_only_backend_filters_and_drains() -> None:
    frames = [frame(ident) for ident in (0x1, 0x2, 0x3, 0x2, 0x4)]
    with RigBus(_RecvOnlyBus(frames), BusSpec("recvonly", "x")) as bus:
        bus.set_filters(filters_for([(0x2, False), (0x4, False)]))
        assert [m.arbitration_id for m in bus.drain()] == [0x2, 0x2, 0x4]
        bus.send(frame(0x5))
        bus.send(frame(0x4))
        assert bus.recv(0.5) is not None and bus.recv() is None


@pytest.mark.parametrize(
    "bad",
    [
        [{"can_id": 1}],
        [{"can_id": 1, "can_mask": -1}],
        [{"can_id": "1", "can_mask": 1}],
        [{"can_id": 1, "can_mask": 1, "extended": "yes"}],
        [{"can_id": 1, "can_mask": 1, "ext": True}],
        ["x"],
    ],
)
def test_bad_filters_one_line(virtual_channel: str, bad: list[Any]) -> None:
    with open_bus(f"virtual:{virtual_channel}") as bus, pytest.raises(BusError) as exc:
        bus.set_filters(bad)
    one_line(exc)
    with pytest.raises(BusError):
        open_bus(f"virtual:{virtual_channel}", can_filters=bad)


# -- udp_multicast guard -----------------------------------------------------------------------


@pytest.fixture
def host_namespace(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(netns.ALLOW_ENV, raising=False)
    monkeypatch.setattr(netns, "net_interfaces", lambda: ["eth0", "lo"])


@pytest.mark.usefixtures("host_namespace")
@pytest.mark.parametrize(
    "spec", ["udp_multicast:239.74.163.2", "udp_multicast", "multicast:239.74.163.2 fd=true"]
)
def test_udp_multicast_refused_in_host_namespace(spec: str) -> None:
    with pytest.raises(BusError) as exc:
        open_bus(spec)
    text = one_line(exc)
    assert "Refusing udp_multicast" in text and "private network namespace" in text
    assert netns.ALLOW_ENV in text and "eth0" in text


def test_udp_multicast_refused_in_this_namespace(monkeypatch: pytest.MonkeyPatch) -> None:
    """No monkeypatching of the interface list: the real check, where it can be made."""
    monkeypatch.delenv(netns.ALLOW_ENV, raising=False)
    if netns.in_private_netns():
        pytest.skip("running inside a private network namespace")
    with pytest.raises(BusError) as exc:
        open_bus("udp_multicast:239.74.163.2")
    assert "Refusing udp_multicast" in one_line(exc)


def test_multicast_override_and_private_detection(monkeypatch: pytest.MonkeyPatch) -> None:
    # never opened here: joining a group in the host namespace would send IGMP out of the machine
    monkeypatch.setattr(netns, "net_interfaces", lambda: ["eth0", "lo"])
    monkeypatch.delenv(netns.ALLOW_ENV, raising=False)
    assert netns.multicast_allowed()[0] is False
    monkeypatch.setenv(netns.ALLOW_ENV, "0")
    assert netns.multicast_allowed()[0] is False
    monkeypatch.setenv(netns.ALLOW_ENV, "1")
    assert netns.multicast_allowed()[0] is True
    monkeypatch.delenv(netns.ALLOW_ENV)
    monkeypatch.setattr(netns, "net_interfaces", lambda: ["lo"])
    assert netns.in_private_netns() and netns.multicast_allowed()[0] is True


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        ("udp_multicast:10.0.0.1", "multicast address"),
        ("udp_multicast:notanaddress", "multicast IP address"),
        ("udp_multicast:ff15:7079:7468:6f6e:6465:6d6f:6d63:6173", "IPv6"),
    ],
)
def test_udp_multicast_channel_checked_before_opening(
    monkeypatch: pytest.MonkeyPatch, spec: str, needle: str
) -> None:
    monkeypatch.delenv(netns.ALLOW_ENV, raising=False)
    monkeypatch.setattr(netns, "net_interfaces", lambda: ["lo"])
    with pytest.raises(BusError) as exc:
        open_bus(spec)
    assert needle in one_line(exc)


# -- SocketCAN (deselected by default: needs a vcan0, e.g. natively or in the VM) ------------------


@pytest.mark.socketcan
def test_socketcan_vcan0_kernel_filters() -> None:
    with (
        open_bus("socketcan:vcan0 fd=true") as tx,
        open_bus("vcan:vcan0", fd=True, can_filters=filters_for([(0x55, False)])) as rx,
    ):
        assert rx.kernel_filtering and rx.is_fd and rx.interface == "socketcan"
        for ident in (0x54, 0x55, 0x56):
            tx.send(frame(ident))
        tx.send(frame(0x55))  # a marker behind the three: once it is in, the others have been filtered
        got_ids = [m.arbitration_id for m in (rx.recv(1.0), rx.recv(1.0)) if m is not None]
        assert got_ids == [0x55, 0x55] and rx.drain() == []
        rx.set_filters(None)
        tx.send(can.Message(arbitration_id=0x77, data=bytes(64), is_fd=True))
        got = rx.recv(1.0)
        assert got is not None and got.is_fd and len(got.data) == 64


@pytest.mark.socketcan
def test_socketcan_more_filters_than_the_kernel_takes() -> None:
    """Past CAN_RAW_FILTER_MAX the rig filters in Python; the result is the same frames."""
    wanted = [(ident, False) for ident in range(0x100, 0x100 + SOCKETCAN_FILTER_MAX + 1)]
    with (
        open_bus("socketcan:vcan0") as tx,
        open_bus("socketcan:vcan0", can_filters=filters_for(wanted)) as rx,
    ):
        assert not rx.kernel_filtering
        for ident in (0x0FF, 0x100, 0x50, 0x300, 0x301, 0x7FF, 0x300):
            tx.send(frame(ident))
        got = [
            m.arbitration_id
            for m in (rx.recv(1.0), rx.recv(1.0), rx.recv(1.0))
            if m is not None
        ]
        assert got == [0x100, 0x300, 0x300] and rx.drain() == []
        rx.set_filters(filters_for(wanted[:3]))
        assert rx.kernel_filtering
