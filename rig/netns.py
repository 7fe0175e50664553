"""A private network namespace for cross-process CAN over ``udp_multicast``.

python-can's ``udp_multicast`` interface carries CAN frames as UDP datagrams to
an IP multicast group, so several *processes* (a plant and an ECU, say) can
share one bus. In the host namespace that traffic would leave the machine, so
the rig only ever uses it inside a private network namespace that has nothing
but the loopback interface::

    unshare -n sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec "$@"' sh CMD...

Rules (all checked on this machine's kernel):

* the group is IPv4 (:data:`DEFAULT_GROUP`); IPv6 groups deliver nothing there;
* every process that should share the bus must run in the *same* namespace:
  :func:`run_in_netns` starts several commands in one, :func:`netns_command`
  wraps one command in a fresh one;
* the sockets also receive their *own* datagrams (multicast loop-back), and
  python-can's ``UdpMulticastBus`` refuses ``receive_own_messages``. The rig
  tags every frame it sends with a per-bus token in ``Message.channel`` (which
  the interface serialises) and drops frames carrying its own token on receipt:
  :class:`SelfFilter`. :func:`rig.bus.open_bus` does this for you, so
  ``receive_own_messages=False`` (and ``True``) mean the same as on other buses.
* :func:`rig.bus.open_bus` refuses ``udp_multicast`` unless
  :func:`in_private_netns` is true or ``RIG_ALLOW_MULTICAST=1`` is set.

Received frames are stamped by the kernel (``SO_TIMESTAMPNS``, wall clock, in
seconds); the rig loop restamps them on its own clock.
"""

from __future__ import annotations

import functools
import os
import secrets
import shlex
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from rig.errors import BusError

if TYPE_CHECKING:
    import can
    import can.typechecking

DEFAULT_GROUP = "239.74.163.2"
"""IPv4 multicast group (administratively scoped) used by the rig's udp_multicast buses."""

MULTICAST_ROUTE = "224.0.0.0/4"
ALLOW_ENV = "RIG_ALLOW_MULTICAST"
"""Environment variable that, set to ``1``, lifts :func:`rig.bus.open_bus`'s netns guard."""

_SETUP = f"ip link set lo up && ip route add {MULTICAST_ROUTE} dev lo"
_SETUP_FAILED = 97  # exit code of the supervisor when the namespace setup fails


def net_interfaces() -> list[str]:
    """Names of the network interfaces of the *current* network namespace.

    Uses ``if_nameindex(3)``, which asks the kernel about the caller's
    namespace; ``/sys/class/net`` is not used because after ``unshare -n``
    (without a new mount namespace) sysfs still shows the host's interfaces.
    Falls back to ``/proc/self/net/dev``, which is per namespace too.
    """
    try:
        return sorted(name for _, name in socket.if_nameindex())
    except OSError:
        pass
    try:
        lines = Path("/proc/self/net/dev").read_text(encoding="ascii").splitlines()[2:]
    except OSError:
        return []
    return sorted(line.split(":", 1)[0].strip() for line in lines if ":" in line)


def in_private_netns() -> bool:
    """True when this process's network namespace has no interface but ``lo``.

    Then multicast traffic cannot leave the machine. This is a heuristic: it
    does not prove the namespace was made by :func:`netns_command`, only that
    nothing but loopback is reachable from it.
    """
    return net_interfaces() == ["lo"]


def multicast_override() -> bool:
    """True when ``RIG_ALLOW_MULTICAST=1`` lifts the private-netns rule."""
    return os.environ.get(ALLOW_ENV) == "1"


def multicast_allowed() -> tuple[bool, str]:
    """Whether :func:`rig.bus.open_bus` may open udp_multicast here, and why (not)."""
    if multicast_override():
        return True, f"{ALLOW_ENV}=1"
    names = net_interfaces()
    if names == ["lo"]:
        return True, "private network namespace (only lo)"
    return False, f"network namespace has interfaces {', '.join(names) or 'none'}"


def netns_command(argv: Sequence[str]) -> list[str]:
    """An argv that runs *argv* in a fresh private netns with ``lo`` up and the multicast route.

    >>> netns_command(["python", "-m", "rig"])[:2]
    ['unshare', '-n']
    """
    if not argv:
        raise BusError("Expected a command for netns_command, but got an empty argv.")
    return ["unshare", "-n", "sh", "-c", f'{_SETUP} && exec "$@"', "sh", *argv]


@functools.cache
def netns_available() -> bool:
    """True when private network namespaces can be made here (root, ``unshare``, ``ip``, a trial).

    The answer is cached for the life of the process.
    """
    if os.geteuid() != 0 or shutil.which("unshare") is None or shutil.which("ip") is None:
        return False
    try:
        trial = subprocess.run(
            netns_command(["true"]), capture_output=True, timeout=10.0, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return False
    return trial.returncode == 0


def run_in_netns(
    argvs: Sequence[Sequence[str]],
    timeout: float,
    *,
    cwd: str | os.PathLike[str] | None = None,
    env: Mapping[str, str] | None = None,
) -> list[subprocess.CompletedProcess[str]]:
    """Run several commands concurrently inside ONE shared private network namespace.

    A small ``sh`` supervisor inside ``unshare -n`` brings ``lo`` up, adds the
    multicast route, starts every command in the background with its stdout
    and stderr going to temporary files, and waits for them all. Returns one
    :class:`subprocess.CompletedProcess` per command, in order. When *timeout*
    seconds pass first, the whole process group is killed; commands that had
    not finished get return code ``-9`` and a note at the end of their stderr.

    Raises :class:`~rig.errors.BusError` when the namespace cannot be set up.
    """
    if not argvs:
        raise BusError("Expected at least one command for run_in_netns, but got none.")
    if not timeout > 0:
        raise BusError(f"Expected run_in_netns timeout greater than 0 s, but got {timeout}.")
    for index, argv in enumerate(argvs):
        if not argv:
            raise BusError(
                f"Expected a command for run_in_netns argv {index}, but got an empty one."
            )
    with tempfile.TemporaryDirectory(prefix="rig-netns-") as tmp:
        work = Path(tmp)
        lines = [f"{_SETUP} || exit {_SETUP_FAILED}"]
        for index, argv in enumerate(argvs):
            out, err = (
                shlex.quote(str(work / f"{index}.out")),
                shlex.quote(str(work / f"{index}.err")),
            )
            lines.append(f"{shlex.join(argv)} >{out} 2>{err} </dev/null & p{index}=$!")
        for index in range(len(argvs)):
            rc = shlex.quote(str(work / f"{index}.rc"))
            lines.append(f"wait $p{index}; echo $? >{rc}")
        script = "\n".join(lines) + "\n"
        proc = subprocess.Popen(
            ["unshare", "-n", "sh", "-c", script],
            cwd=cwd,
            env=dict(env) if env is not None else None,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,  # the supervisor's own messages (setup failures)
            start_new_session=True,
        )
        try:
            _, supervisor_err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            _kill_group(proc)
            _, supervisor_err = proc.communicate()
        if proc.returncode == _SETUP_FAILED:
            reason = " ".join(supervisor_err.decode(errors="replace").split()) or "no message"
            raise BusError(f"Cannot set up the private network namespace (unshare -n): {reason}")
        results: list[subprocess.CompletedProcess[str]] = []
        for index, argv in enumerate(argvs):
            stdout = _read(work / f"{index}.out")
            stderr = _read(work / f"{index}.err")
            rc_text = _read(work / f"{index}.rc").strip()
            if rc_text.isdigit():
                returncode = int(rc_text)  # as sh reports it: 128 + N for signal N
            else:
                returncode = -signal.SIGKILL
                stderr += f"\nrig.netns: killed after the run_in_netns timeout of {timeout} s\n"
            results.append(subprocess.CompletedProcess(list(argv), returncode, stdout, stderr))
        return results


def _kill_group(proc: subprocess.Popen[bytes]) -> None:
    """Kill the process group that *proc* leads (it was started with a new session)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        return
    deadline = time.monotonic() + 2.0
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        return ""


class SelfFilter:
    """Recognises a bus's own frames when a udp_multicast socket loops them back.

    :meth:`tag` writes a per-bus token into ``Message.channel`` before the
    frame is sent (the udp_multicast interface serialises that field) and
    returns the previous value so the caller can restore it; :meth:`is_own`
    tells a received frame carrying that token. Frames from peers that do not
    tag (plain python-can) are never taken for own frames.
    """

    __slots__ = ("dropped", "token")

    def __init__(self, token: str | None = None) -> None:
        self.token: str = token or f"rig-{os.getpid()}-{secrets.token_hex(4)}"
        self.dropped: int = 0

    def tag(self, msg: can.Message) -> can.typechecking.Channel | None:
        """Mark *msg* as ours; return the ``channel`` it had."""
        previous: can.typechecking.Channel | None = msg.channel
        msg.channel = self.token
        return previous

    def is_own(self, msg: can.Message) -> bool:
        """True when *msg* was sent by the bus that owns this filter."""
        return msg.channel == self.token


__all__ = [
    "ALLOW_ENV",
    "DEFAULT_GROUP",
    "MULTICAST_ROUTE",
    "SelfFilter",
    "in_private_netns",
    "multicast_allowed",
    "multicast_override",
    "net_interfaces",
    "netns_available",
    "netns_command",
    "run_in_netns",
]
