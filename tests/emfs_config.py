"""Test helper: configs/emfs_fuel.yaml on its own in-process bus channel, with top-level edits."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from rig.config import RigConfig, parse_config

EMFS = Path(__file__).resolve().parents[1] / "configs" / "emfs_fuel.yaml"


def emfs(channel: str, **edits: Any) -> RigConfig:
    """The EMFS fuel rig on ``local:<channel>`` (each test its own bus), top-level keys replaced."""
    doc: dict[str, Any] = yaml.safe_load(EMFS.read_text())
    doc["bus"] = f"local:{channel}"
    doc.update(edits)
    return parse_config(doc, EMFS, yaml.safe_dump(doc))
