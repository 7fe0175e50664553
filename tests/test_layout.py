"""The layout rules of DEVELOPERS.md, enforced: who may import whom, and lint/type cleanliness."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUNTIME_ONLY = ("rig.bus", "rig.codec", "rig.e2e", "rig.log", "rig.loop", "rig.netns", "rig.cli", "rig.binding",
                "rig.sinks", "rig.faults", "rig.view", "rig.plot", "can", "cantools", "mcap")


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


@pytest.mark.parametrize(("package", "forbidden"), [("controllers", "plant_models"), ("plant_models", "controllers")])
def test_models_stay_apart_and_know_nothing_of_the_bus(package: str, forbidden: str) -> None:
    for path in sorted((ROOT / package).rglob("*.py")):
        for name in imports_of(path):
            assert not (name == forbidden or name.startswith(forbidden + ".")), f"{path} imports {name}"
            assert not any(name == r or name.startswith(r + ".") for r in RUNTIME_ONLY), f"{path} imports {name}"


def test_py_typed_shipped() -> None:
    for package in ("rig", "plant_models", "controllers"):
        assert (ROOT / package / "py.typed").exists()


def _tool(name: str) -> list[str]:
    exe = Path(sys.executable).with_name(name)
    if exe.exists():
        return [str(exe)]
    found = shutil.which(name)
    if found is None:
        pytest.skip(f"{name} not installed")
    return [found]


def test_ruff_clean() -> None:
    r = subprocess.run([*_tool("ruff"), "check", "rig", "plant_models", "controllers", "tests", "bench"],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:]


def test_mypy_clean() -> None:
    r = subprocess.run([*_tool("mypy")], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:]
