"""rig.nodes.Profile: time tables on outputs."""

from __future__ import annotations

from pathlib import Path

import pytest

from rig.errors import ConfigError
from rig.model import Overrides
from rig.nodes import Profile


def table() -> dict[str, object]:
    return {"outputs": {"a": {"points": [[0, 1], [1, 3], [1, 10], [2, 0]]},
                        "s": {"interpolate": "step", "points": [[0.5, 2], [1.5, 4]]}}}


def test_linear_step_and_jumps_match_a_search() -> None:
    p = Profile(table())
    dt = 0.01
    for k in range(300):
        p.step(k * dt, dt)
        te = (k + 1) * dt
        for name, (ts, vs, step) in p._tables.items():
            assert p.outputs[name] == pytest.approx(Profile.value_at(te, ts, vs, step)), (name, te)
    assert p.outputs["a"] == 0.0 and p.outputs["s"] == 4.0


def test_time_going_back_searches_again() -> None:
    p = Profile(table())
    p.step(1.9, 0.1)
    p.step(0.0, 0.25)
    assert p.outputs["a"] == pytest.approx(1.5)
    assert p.outputs["s"] == 2.0


@pytest.mark.parametrize("bad", [
    {"outputs": {"a": {"points": [[1, 0], [0, 1]]}}},
    {"outputs": {"a": {"points": []}}},
    {"outputs": {"a": {"points": [[0, 1]], "interpolate": "cubic"}}},
    {"outputs": {}},
])
def test_bad_tables_are_one_line_errors(bad: dict[str, object]) -> None:
    with pytest.raises(ConfigError) as err:
        Profile(bad)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(("bad", "needle"), [
    ({"outputs": {"a": {"points": [[0, 1]], "interpolation": "step"}}}, 'unknown key(s) interpolation'),
    ({"outputs": {"a": {"points": [[0, 1]]}}, "output": {}}, "unknown Profile parameter(s) output"),
    ({"outputs": {"a": {"points": [[0, True]]}}}, "points must be"),
    ({"outputs": {"a": {"points": [[0, 1]], "unit": ["deg"]}}}, "unit must be a string"),
    ({"outputs": {"a": {"points": [[0, 1], [float("nan"), 2]]}}}, "point 1 is not finite"),
])
def test_profile_errors_name_the_config_key(bad: dict[str, object], needle: str) -> None:
    where = "configs/x.yaml: nodes.operator.params"
    for call in (Profile, Profile.declared_ports):
        with pytest.raises(ConfigError) as err:
            call(Overrides(bad, where))
        text = str(err.value)
        assert text.startswith(f"{where}: ") and needle in text and "\n" not in text


def test_profile_from_a_parameter_file(tmp_path: Path) -> None:
    f = tmp_path / "operator.yaml"
    f.write_text('outputs:\n  value: {pla_deg: {unit: deg, points: [[0, 10], [1, 30]]}}\n  unit: "-"\n  source: bench sheet\n')
    p = Profile(f)
    p.step(0.0, 0.5)
    assert p.outputs["pla_deg"] == pytest.approx(20.0) and p.OUTPUTS["pla_deg"].unit == "deg"
    f.write_text('outputs:\n  value: {pla_deg: {points: [[1, 10], [0, 30]]}}\n  unit: "-"\n  source: bench sheet\n')
    with pytest.raises(ConfigError) as err:
        Profile(f)
    assert str(err.value).startswith(f"{f}: ") and "times must not decrease" in str(err.value)
