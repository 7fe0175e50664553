"""Shared pytest fixtures and hooks.

Markers ``socketcan`` and ``netns`` are registered in pyproject.toml.
"""

from __future__ import annotations

import os
import uuid

import pytest

# numba compiles the plants for the "generic" x86-64 CPU in test runs (before any test module imports
# numba): its in-tree cache then also serves the SocketCAN tests in the QEMU guest (-cpu max, ~20x
# slower under TCG), which would otherwise compile every plant again (tests/socketcan/run-in-vm).
# Subprocesses of the tests inherit it. Benchmarks and rig runs outside pytest keep the host's CPU.
os.environ.setdefault("NUMBA_CPU_NAME", "generic")

#: the malformed corpora are read by tests (test_bad_*.py, test_seq_file.py), never collected
collect_ignore = ["bad_input"]


def _vcan0_present() -> bool:
    return os.path.exists("/sys/class/net/vcan0")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip ``socketcan`` tests without a vcan0 interface and ``netns`` tests where private network
    namespaces cannot be made (tests/socketcan/run-in-vm gives the first a real kernel)."""
    if not _vcan0_present():
        no_vcan = pytest.mark.skip(reason="no vcan0 here: run tests/socketcan/run-in-vm, or modprobe vcan")
        for item in items:
            if item.get_closest_marker("socketcan") is not None:
                item.add_marker(no_vcan)
    netns_items = [item for item in items if item.get_closest_marker("netns") is not None]
    if not netns_items:
        return
    from rig.netns import netns_available

    if netns_available():
        return
    skip = pytest.mark.skip(reason="needs root, unshare and ip to make a private network namespace")
    for item in netns_items:
        item.add_marker(skip)


@pytest.fixture
def virtual_channel() -> str:
    """A virtual-bus channel name no other test uses."""
    return f"test-{uuid.uuid4().hex[:12]}"
