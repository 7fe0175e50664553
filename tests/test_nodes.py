"""rig.nodes.Profile: time tables on outputs."""

from __future__ import annotations

import pytest

from rig.errors import ConfigError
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
