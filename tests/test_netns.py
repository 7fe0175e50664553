"""rig.netns: private network namespaces and cross-process udp_multicast through open_bus."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import can
import pytest

from rig import netns
from rig.errors import BusError

ROOT = Path(__file__).resolve().parent.parent
PEER = str(ROOT / "tests" / "_netns_peer.py")
PY = sys.executable


def child_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != netns.ALLOW_ENV}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


# -- no namespace needed -----------------------------------------------------------------------


def test_netns_command_shape() -> None:
    argv = netns.netns_command(["python", "-c", "print('a b')"])
    assert argv[:3] == ["unshare", "-n", "sh"]
    assert "ip link set lo up" in argv[4] and "ip route add 224.0.0.0/4 dev lo" in argv[4]
    assert argv[-4:] == ["sh", "python", "-c", "print('a b')"]
    with pytest.raises(BusError):
        netns.netns_command([])


def test_run_in_netns_rejects_bad_arguments() -> None:
    for argvs, timeout in (([], 1.0), ([["true"]], 0.0), ([["true"], []], 1.0)):
        with pytest.raises(BusError) as exc:
            netns.run_in_netns(argvs, timeout)
        assert "\n" not in str(exc.value)


def test_self_filter_tags_and_recognises() -> None:
    mine, other = netns.SelfFilter(), netns.SelfFilter()
    assert mine.token != other.token
    msg = can.Message(arbitration_id=1, channel="orig")
    previous = mine.tag(msg)
    assert previous == "orig" and mine.is_own(msg) and not other.is_own(msg)
    assert not mine.is_own(can.Message(arbitration_id=1))


def test_default_group_is_ipv4_multicast() -> None:
    import ipaddress

    address = ipaddress.ip_address(netns.DEFAULT_GROUP)
    assert address.version == 4 and address.is_multicast


# -- in a namespace ----------------------------------------------------------------------------


@pytest.mark.netns
def test_netns_has_only_lo_and_passes_the_guard() -> None:
    pytest.importorskip("msgpack", reason="python-can's udp_multicast needs msgpack")
    code = (
        "from rig import netns; from rig.bus import open_bus; import can;"
        "assert netns.in_private_netns(), netns.net_interfaces();"
        "b = open_bus('udp_multicast', receive_own_messages=True);"
        "b.send(can.Message(arbitration_id=5, data=b'x'));"
        "m = b.recv(2.0); b.close(); b.close();"
        "print(m.arbitration_id, bytes(m.data), m.channel, m.is_rx, b.own_frames_dropped)"
    )
    result = netns.run_in_netns([[PY, "-c", code]], timeout=15, cwd=ROOT, env=child_env())[0]
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["5", "b'x'", "239.74.163.2", "False", "0"]


@pytest.mark.netns
def test_run_in_netns_shares_one_namespace() -> None:
    show = ["readlink", "/proc/self/ns/net"]
    results = netns.run_in_netns([show, show], timeout=10)
    assert [r.returncode for r in results] == [0, 0]
    first, second = (r.stdout.strip() for r in results)
    assert first == second and first.startswith("net:")
    assert first != os.readlink("/proc/self/ns/net")
    alone = netns.run_in_netns([show], timeout=10)[0].stdout.strip()
    assert alone != first  # every call gets a fresh namespace


@pytest.mark.netns
def test_run_in_netns_captures_and_times_out() -> None:
    start = time.monotonic()
    results = netns.run_in_netns(
        [["sh", "-c", "echo out; echo err >&2; exit 3"], ["sleep", "30"]], timeout=1.0
    )
    assert time.monotonic() - start < 5
    done, killed = results
    assert (done.returncode, done.stdout, done.stderr) == (3, "out\n", "err\n")
    assert killed.returncode == -9 and "timeout" in killed.stderr


@pytest.mark.netns
def test_netns_command_runs_in_a_private_namespace() -> None:
    import subprocess

    code = "from rig import netns; print(netns.net_interfaces())"
    out = subprocess.run(
        netns.netns_command([PY, "-c", code]),
        capture_output=True,
        text=True,
        timeout=15,
        cwd=ROOT,
        env=child_env(),
        check=True,
    )
    assert out.stdout.strip() == "['lo']"


@pytest.mark.netns
@pytest.mark.parametrize("fd", [True, False], ids=["fd", "classic"])
def test_two_processes_exchange_1000_frames(fd: bool) -> None:
    pytest.importorskip("msgpack", reason="python-can's udp_multicast needs msgpack")
    spec = f"udp_multicast:{netns.DEFAULT_GROUP} fd={'true' if fd else 'false'}"
    start = time.monotonic()
    results = netns.run_in_netns(
        [[PY, PEER, "a", "b", "500", spec], [PY, PEER, "b", "a", "500", spec]],
        timeout=18,
        cwd=ROOT,
        env=child_env(),
    )
    wall = time.monotonic() - start
    for result in results:
        assert result.returncode == 0, result.stderr
    stats = [json.loads(r.stdout.strip().splitlines()[-1]) for r in results]
    for side in stats:
        assert side["sent"] == 500
        assert side["received"] == 500  # the other side's 500, all distinct and intact
        assert side["peer_confirmed"] == 500
        assert side["bad_payload"] == 0 and side["duplicates"] == 0
        assert side["own_seen"] == 0  # own frames never reach the application
        assert 500 <= side["own_dropped"] <= side["sent_total"]
        assert side["is_fd"] is fd
        assert side["fd_received"] == (250 if fd else 0)
    assert wall < 20
