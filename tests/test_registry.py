"""Model registry (rig/registry.py): entry points ``rig.models``, ``module:Class`` paths, errors."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from rig.config import load_config
from rig.errors import ConfigError
from rig.model import Model
from rig.nodes import Profile
from rig.registry import ENTRY_POINT_GROUP, known_models, registrations, resolve_model

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
SHIPPED = [p for p in CONFIGS if not p.name.endswith(".plot.yaml")]
DIST = "hil-rig"


@pytest.fixture(autouse=True)
def _fresh_registry() -> Iterator[None]:
    registrations.cache_clear()
    yield
    registrations.cache_clear()


def _config_models() -> dict[str, set[str]]:
    """Model name -> the shipped configs that use it."""
    used: dict[str, set[str]] = {}
    for path in SHIPPED:
        for node in load_config(path).nodes.values():
            used.setdefault(node.model, set()).add(path.name)
    return used


def test_every_shipped_config_model_resolves() -> None:
    assert len(SHIPPED) >= 4
    used = _config_models()
    assert "fhev.powertrain" in used and "decu" in used
    for name, where in sorted(used.items()):
        cls = resolve_model(name, ", ".join(sorted(where)))
        assert issubclass(cls, Model), name


def test_project_models_come_from_its_entry_points() -> None:
    ours = {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.dist and ep.dist.name == DIST}
    # the short names the shipped configs use are this distribution's entry points (or the rig's own)
    short = {name for name in _config_models() if ":" not in name}
    assert short - set(ours) == {"profile"}
    assert resolve_model("profile", "x") is Profile
    assert {"fhev.engine", "fhev.isg", "fhev.hydraulics", "fhev.driveline"} <= set(ours)
    for name, target in ours.items():
        assert known_models()[name] == target
        cls = resolve_model(name, "x")
        assert issubclass(cls, Model) and cls.__module__.startswith(("plant_models.", "controllers.")), name
    # the runtime names no application package: only the entry points do
    for path in sorted((ROOT / "rig").rglob("*.py")):
        text = path.read_text()
        assert '"plant_models.' not in text and '"controllers.' not in text, path


def test_module_class_paths() -> None:
    assert resolve_model("rig.nodes:Profile", "x") is Profile
    with pytest.raises(ConfigError, match=r'^cfg.yaml: nodes.a.model: module "rig.nodes" has no class "Nope"\.$'):
        resolve_model("rig.nodes:Nope", "cfg.yaml: nodes.a.model")
    with pytest.raises(ConfigError, match=r'cannot import model module "no_such_pkg_x"'):
        resolve_model("no_such_pkg_x:Y", "cfg.yaml")


def test_unknown_name_is_one_line() -> None:
    with pytest.raises(ConfigError) as err:
        resolve_model("fhev.nope", "cfg.yaml: nodes.pt.model")
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith('cfg.yaml: nodes.pt.model: unknown model "fhev.nope" (known: decu, decu.fuel_flow, ')
    assert "fhev.powertrain" in text and "profile" in text and text.endswith('or use "module:Class").')


def _dist(root: Path, name: str, entries: dict[str, str]) -> None:
    info = root / f"{name.replace('-', '_')}-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 1.0\n")
    body = "".join(f"{k} = {v}\n" for k, v in entries.items())
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\n{body}")


def test_third_party_name_and_duplicates(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _dist(tmp_path / "a", "rig-extra-a", {"extra.profile": "rig.nodes:Profile", "fhev.powertrain": "extra_a:Pt"})
    _dist(tmp_path / "b", "rig-extra-b", {"profile": "extra_b:Profile"})
    monkeypatch.syspath_prepend(str(tmp_path / "a"))
    assert resolve_model("extra.profile", "x") is Profile  # a third party registers as the project does
    with pytest.raises(ConfigError) as err:
        resolve_model("fhev.powertrain", "cfg.yaml: nodes.pt.model")
    text = str(err.value)
    assert "\n" not in text and text.startswith('cfg.yaml: nodes.pt.model: model "fhev.powertrain" is registered 2 times')
    assert 'distribution "hil-rig" (plant_models.fhev.powertrain:Powertrain)' in text
    assert 'distribution "rig-extra-a" (extra_a:Pt)' in text
    with pytest.raises(ConfigError, match=r'model "fhev.powertrain" is registered 2 times'):
        known_models()
    assert resolve_model("decu", "x").__name__ == "DECU"  # other names are not affected

    # the rig's own name cannot be taken over either
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p != str(tmp_path / "a")])
    monkeypatch.syspath_prepend(str(tmp_path / "b"))
    registrations.cache_clear()
    with pytest.raises(ConfigError, match=r'model "profile" is registered 2 times, by the rig \(built in\) \(rig.nodes:Profile\) and distribution "rig-extra-b" \(extra_b:Profile\)'):
        resolve_model("profile", "x")
