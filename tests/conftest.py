"""Shared pytest fixtures and hooks.

Markers ``socketcan`` and ``netns`` are registered in pyproject.toml.
"""

from __future__ import annotations

import uuid

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip ``netns``-marked tests where private network namespaces cannot be made."""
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
