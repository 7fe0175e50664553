"""``rig monitor --bus socketcan:vcan0 --dbc ... --once S`` on real SocketCAN: the values of an
E2E-protected message appear with their units, unknown ids and a wrong-length frame are counted,
the sender going silent makes it TIMEOUT.

Run with ``tests/socketcan/run-in-vm -q -k monitor`` (a VM with a real kernel where this one has no
vcan; see tests/socketcan/README.md); it skips where there is no vcan0. The monitor is another
process; the test sends with python-can's socketcan interface. No timing assertions: under TCG
emulation a Python process needs seconds to start, so the test waits until the monitor has its CAN
socket, sends for SEND_S seconds, and the monitor's snapshot comes ONCE_S after it opened the bus.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest
from vcan import CHANNEL

from rig.codec.database import compile_database
from rig.dbc import load_dbc
from rig.e2e import E2ETransmitter, e2e_spec

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "dbc" / "agt1500_emfs.dbc"
SEND_S = 3.0  # sending from the moment the monitor has its CAN socket
ONCE_S = 6.0  # the monitor's snapshot, after it opened the bus: the sender silent for 3 s by then

pytestmark = pytest.mark.socketcan


def wait_for_socket(pid: int, timeout_s: float = 180.0) -> None:
    """Until process ``pid`` has a socket open (its CAN bus: the monitor opens no other before it),
    however long its imports take under emulation."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with contextlib.suppress(OSError):
            for fd in os.listdir(f"/proc/{pid}/fd"):
                with contextlib.suppress(OSError):
                    if os.readlink(f"/proc/{pid}/fd/{fd}").startswith("socket:"):
                        return
        time.sleep(0.05)
    raise AssertionError(f"rig monitor (pid {pid}) opened no socket in {timeout_s:g} s")


def test_monitor_once_on_vcan0() -> None:
    fuel = compile_database(load_dbc(DBC)).get_message_by_name("EMFS_Fuel")
    spec = e2e_spec(fuel)
    assert spec is not None
    tx = E2ETransmitter(fuel, spec)
    monitor = subprocess.Popen([sys.executable, "-m", "rig", "monitor", "--bus", f"socketcan:{CHANNEL}",
                                "--dbc", str(DBC), "--once", str(ONCE_S)], cwd=ROOT, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        wait_for_socket(monitor.pid)
        with can.Bus(interface="socketcan", channel=CHANNEL) as bus:
            start = time.monotonic()
            k = 0
            while time.monotonic() - start < SEND_S:
                data = tx.encode({"FuelFlow": 812.5, "FuelFlowVoltage": 4.06, "MeteringValvePosition": 40.0})
                bus.send(can.Message(arbitration_id=fuel.frame_id, data=data, is_extended_id=False))
                if k % 100 == 0:
                    bus.send(can.Message(arbitration_id=0x7AB, data=b"\x01\x02", is_extended_id=False))
                    bus.send(can.Message(arbitration_id=fuel.frame_id, data=b"\x00", is_extended_id=False))
                k += 1
                time.sleep(0.01)
        out, err = monitor.communicate(timeout=ONCE_S + 180)
    finally:
        if monitor.poll() is None:
            monitor.kill()
            monitor.communicate()
    assert monitor.returncode == 0, err
    assert "Traceback" not in err
    line = next(r for r in out.splitlines() if r.lstrip().startswith("EMFS_Fuel"))
    assert "0x202" in line and "TIMEOUT" in line and "VALID" in line, out
    assert "FuelFlow=812.5 PPH" in out and "FuelFlowVoltage=4.06 V" in out, out
    assert "(0x7AB)" in out and "bad frames 0" not in out, out
    assert 'message "EMFS_Fuel" not received for' in out, out
