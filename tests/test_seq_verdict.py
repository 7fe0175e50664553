"""The verdict combination rule (rig.sequence.verdict.combine), over every combination of up to 3."""

from __future__ import annotations

import itertools

import pytest

from rig.sequence.verdict import Verdict, combine

V = Verdict
ALL = tuple(Verdict)
COMBINATIONS = [combo for n in range(4) for combo in itertools.product(ALL, repeat=n)]
SEVERITY = [V.PASS, V.INCONCLUSIVE, V.FAIL, V.ERROR, V.ABORTED]  # worst last


def test_every_combination_obeys_the_rules() -> None:
    assert len(COMBINATIONS) == 1 + 6 + 36 + 216
    for combo in COMBINATIONS:
        got = combine(combo)
        judged = [v for v in combo if v is not V.SKIPPED]
        where = f"combine({[v.name for v in combo]}) = {got.name}"
        # a failure (or worse) can never pass, be skipped or be inconclusive
        if V.FAIL in combo:
            assert got in (V.FAIL, V.ERROR, V.ABORTED), where
        if V.ERROR in combo:
            assert got in (V.ERROR, V.ABORTED), where
        if V.ABORTED in combo:
            assert got is V.ABORTED, where
        if V.INCONCLUSIVE in combo:
            assert got is not V.PASS, where
        # PASS only when something passed and nothing else was judged
        assert (got is V.PASS) == (bool(judged) and all(v is V.PASS for v in judged)), where
        # SKIPPED only when everything was skipped
        assert (got is V.SKIPPED) == (bool(combo) and not judged), where
        # the result is one of its parts (or INCONCLUSIVE for nothing at all)
        assert got in combo or (not combo and got is V.INCONCLUSIVE), where
        # the worst part wins
        if judged:
            assert got is max(judged, key=SEVERITY.index), where
        # order does not matter, and generators are fine
        for perm in itertools.permutations(combo):
            assert combine(perm) is got, where
        assert combine(v for v in combo) is got, where


def test_nothing_to_judge_is_inconclusive() -> None:
    assert combine([]) is V.INCONCLUSIVE
    assert combine(iter(())) is V.INCONCLUSIVE


@pytest.mark.parametrize(
    ("parts", "expected"),
    [
        ([V.PASS], V.PASS),
        ([V.PASS, V.PASS, V.PASS], V.PASS),
        ([V.PASS, V.FAIL, V.PASS], V.FAIL),
        ([V.SKIPPED, V.FAIL], V.FAIL),
        ([V.SKIPPED, V.PASS], V.PASS),
        ([V.SKIPPED, V.SKIPPED], V.SKIPPED),
        ([V.SKIPPED, V.INCONCLUSIVE], V.INCONCLUSIVE),
        ([V.PASS, V.INCONCLUSIVE], V.INCONCLUSIVE),
        ([V.FAIL, V.INCONCLUSIVE], V.FAIL),
        ([V.FAIL, V.ERROR], V.ERROR),
        ([V.ERROR, V.ABORTED, V.FAIL], V.ABORTED),
    ],
)
def test_hand_picked(parts: list[Verdict], expected: Verdict) -> None:
    assert combine(parts) is expected


def test_combining_in_groups_is_the_same_as_all_at_once() -> None:
    """Measurements -> step -> case gives the case the verdict of all its measurements at once."""
    groups = [combo for n in (1, 2) for combo in itertools.product(ALL, repeat=n)]
    for a in groups:
        for b in groups:
            assert combine([combine(a), combine(b)]) is combine(a + b), (a, b)


def test_a_failed_measurement_never_yields_a_passing_case() -> None:
    steps = [combine([V.PASS, V.PASS]), combine([V.PASS, V.FAIL]), combine([V.SKIPPED])]
    assert combine(steps) is V.FAIL


def test_values_and_passed() -> None:
    assert [v.value for v in ALL] == ["pass", "fail", "error", "skipped", "inconclusive", "aborted"]
    assert [v for v in ALL if v.passed] == [V.PASS]
