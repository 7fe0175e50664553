"""rig.vbus ``local``: the lean in-process bus."""

from __future__ import annotations

import can

from rig.bus import filters_for, open_bus


def frame(i: int, ext: bool = False) -> can.Message:
    return can.Message(arbitration_id=i, is_extended_id=ext, data=bytes([i & 0xFF]) * 8)


def test_frames_reach_the_other_buses_not_the_sender() -> None:
    with open_bus("local:t1") as a, open_bus("local:t1") as b, open_bus("local:t1") as c, open_bus("local:other") as d:
        a.send(frame(0x10))
        b.send(frame(0x20))
        assert [m.arbitration_id for m in a.drain()] == [0x20]
        assert [m.arbitration_id for m in b.drain()] == [0x10]
        assert [m.arbitration_id for m in c.drain()] == [0x10, 0x20]
        assert d.drain() == []


def test_filters_apply_on_delivery() -> None:
    with open_bus("local:t2") as a, open_bus("local:t2") as b:
        assert b.kernel_filtering
        b.set_filters(filters_for([(0x10, False), (0x123456, True)]))
        for i, ext in ((0x10, False), (0x11, False), (0x10, True), (0x123456, True)):
            a.send(frame(i, ext))
        assert [(m.arbitration_id, m.is_extended_id) for m in b.drain()] == [(0x10, False), (0x123456, True)]
        b.set_filters([{"can_id": 0x100, "can_mask": 0x700, "extended": False}])  # a mask filter
        for i in (0x100, 0x1FF, 0x200):
            a.send(frame(i))
        assert [m.arbitration_id for m in b.drain()] == [0x100, 0x1FF]


def test_receive_own_messages_and_drain_limit() -> None:
    with open_bus("local:t3", receive_own_messages=True) as a:
        for i in range(5):
            a.send(frame(i))
        assert [m.arbitration_id for m in a.drain(max_frames=3)] == [0, 1, 2]
        assert [m.arbitration_id for m in a.drain()] == [3, 4]


def test_close_twice_and_python_can_entry_point() -> None:
    bus = can.Bus(interface="local", channel="t4")
    bus.shutdown()
    bus.shutdown()
    rb = open_bus("local:t4")
    rb.close()
    rb.close()
