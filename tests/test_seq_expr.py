"""rig.sequence.expr: the condition language, its values, der/filt state and its one-line errors."""

from __future__ import annotations

import dataclasses
import io
import itertools
import math
import tokenize
from collections.abc import Callable, Mapping
from pathlib import Path

import pytest

from rig.errors import ConfigError
from rig.sequence import expr as expr_module
from rig.sequence.errors import SequenceError, SourcePos
from rig.sequence.expr import Evaluator, Expr, parse_expr

POS = SourcePos("dir/a.seq.yaml", 7, 10)  # the expression's first character
PERIOD_NS = 1_000_000
MODES = {"Electric": 2.0, "Hybrid": 3.0, "Off": 0.0}


class Signals:
    """A fake rig: a dict of values, getters that read it live, and who was resolved."""

    def __init__(self, **values: float) -> None:
        self.values: dict[str, float] = {
            "A.x": 3.0, "B.y": -1.5, "C.$valid": 1.0, "C.$timeout": 0.0, "C.$e2e": 4.0,
            "node:pt.jerk_mps3": 2.0, "V.Mode": 2.0, "N.nan": math.nan, "R.r": 0.0,
        }
        self.values.update({k.replace("__", "."): v for k, v in values.items()})
        self.resolved: list[str] = []

    def resolve(self, name: str) -> Callable[[], float]:
        if name not in self.values:
            raise KeyError(f'no signal "{name}" in this run')
        self.resolved.append(name)
        return lambda: self.values[name]

    def choices(self, name: str) -> Mapping[str, float] | None:
        return MODES if name == "V.Mode" else None

    def bind(self, text: str) -> Evaluator:
        return parse_expr(text, POS).bind(self.resolve, self.choices, PERIOD_NS)


def value(text: str) -> float:
    return Signals().bind(text).step(0)


# A.x = 3, B.y = -1.5, C.$valid = 1, C.$timeout = 0, C.$e2e = 4, node:pt.jerk_mps3 = 2, V.Mode = 2
ALLOWED = [
    ("2.5", 2.5), ("7", 7.0), ("1e3", 1000.0), ("A.x", 3.0), ("node:pt.jerk_mps3", 2.0),
    ("C.$valid", 1.0), ("C.$timeout", 0.0), ("C.$e2e", 4.0),
    ("A.x + B.y", 1.5), ("A.x - B.y", 4.5), ("A.x * B.y", -4.5), ("B.y / A.x", -0.5),
    ("A.x + 1", 4.0), ("A.x - 1", 2.0), ("A.x * 2", 6.0), ("A.x / 2", 1.5), ("1 - A.x", -2.0),
    ("8 / A.x", 8 / 3), ("-A.x", -3.0), ("+A.x", 3.0), ("- -A.x", 3.0), ("-(2 + 3)", -5.0),
    ("A.x + 1 * 2", 5.0), ("(A.x + 1) * 2", 8.0), ("A.x - B.y - 1", 3.5), ("12 / A.x / 2", 2.0),
    ("A.x / 0", math.inf), ("B.y / 0", -math.inf), ("A.x / (A.x - A.x)", math.inf),
    ("A.x / -0.0", -math.inf),
    ("A.x < 4", 1.0), ("A.x < 3", 0.0), ("A.x <= 3", 1.0), ("A.x <= 2.9", 0.0),
    ("A.x > 2", 1.0), ("A.x > 3", 0.0), ("A.x >= 3", 1.0), ("A.x >= 3.1", 0.0),
    ("A.x == 3", 1.0), ("A.x == 2", 0.0), ("A.x != 2", 1.0), ("A.x != 3", 0.0),
    ("A.x > B.y", 1.0), ("A.x < B.y", 0.0), ("A.x <= A.x", 1.0), ("A.x >= B.y", 1.0),
    ("A.x == A.x", 1.0), ("A.x != B.y", 1.0),
    ("4 > A.x", 1.0), ("3 >= A.x", 1.0), ("2 < A.x", 1.0), ("3 <= A.x", 1.0), ("3 == A.x", 1.0),
    ("2 != A.x", 1.0), ("1 < 2", 1.0), ("2 < 1", 0.0),
    ("0 < A.x < 5", 1.0), ("0 < A.x < 2", 0.0), ("B.y < 0 < A.x", 1.0), ("B.y < A.x < 0", 0.0),
    ("1 < 2 < A.x <= 3", 1.0),
    ("A.x > 1 and B.y < 0", 1.0), ("A.x > 1 and B.y > 0", 0.0), ("A.x > 5 and B.y < 0", 0.0),
    ("A.x > 5 or B.y < 0", 1.0), ("A.x > 5 or B.y > 0", 0.0), ("A.x > 1 or B.y > 0", 1.0),
    ("A.x and C.$valid", 1.0), ("A.x and C.$timeout", 0.0), ("C.$timeout or B.y", 1.0),
    ("A.x > 1 and B.y < 0 and C.$valid == 1", 1.0), ("A.x > 1 and B.y < 0 and C.$valid == 0", 0.0),
    ("C.$timeout or C.$timeout or A.x", 1.0), ("not A.x", 0.0), ("not C.$timeout", 1.0),
    ("not (A.x > 5)", 1.0), ("not A.x > 5", 1.0), ("not 0", 1.0), ("1 and 0", 0.0), ("0 or 2", 1.0),
    ("(A.x > 1) + (B.y < 0) + C.$valid", 3.0),
    ("abs(B.y)", 1.5), ("abs(A.x)", 3.0), ("abs(-2)", 2.0), ("abs(A.x - B.y) < 5", 1.0),
    ("min(A.x, B.y)", -1.5), ("min(A.x, B.y, -7)", -7.0), ("max(A.x, B.y)", 3.0),
    ("max(A.x, B.y, 10, C.$e2e)", 10.0), ("min(1, 2)", 1.0), ("max(2, A.x) * 2", 6.0),
    ("V.Mode == 'Electric'", 1.0), ("V.Mode == \"Hybrid\"", 0.0), ("V.Mode != 'Hybrid'", 1.0),
    ("'Electric' == V.Mode", 1.0), ("'Off' != V.Mode", 1.0),
    ("V.Mode == 'Electric' and A.x > 1", 1.0),
    ("abs(A.x - B.y) < 5 and C.$valid == 1", 1.0),
    ("(A.x +\n B.y)", 1.5), ("  A.x  ", 3.0), ("A.x # a comment", 3.0),
]


@pytest.mark.parametrize(("text", "expected"), ALLOWED, ids=[t for t, _ in ALLOWED])
def test_allowed_construct_has_the_hand_computed_value(text: str, expected: float) -> None:
    got = value(text)
    assert got == pytest.approx(expected, rel=1e-15), text
    assert isinstance(got, float)


def test_nan_is_false_and_zero_by_zero_is_nan() -> None:
    assert math.isnan(value("N.nan"))
    assert math.isnan(value("0 / 0"))
    assert math.isnan(value("(A.x - A.x) / 0"))
    assert value("N.nan and 1") == 0.0
    assert value("N.nan or 0") == 0.0
    assert value("not N.nan") == 1.0
    assert value("N.nan == N.nan") == 0.0
    signals = Signals()
    assert signals.bind("N.nan").holds(0) is False
    assert signals.bind("A.x").holds(0) is True
    assert signals.bind("C.$timeout").holds(0) is False


def test_values_are_read_live_every_step() -> None:
    signals = Signals()
    ev = signals.bind("A.x > 2 and V.Mode == 'Electric'")
    assert ev.step(0) == 1.0
    signals.values["A.x"] = 1.0
    assert ev.step(PERIOD_NS) == 0.0
    signals.values["A.x"] = 2.5
    signals.values["V.Mode"] = 3.0
    assert ev.step(2 * PERIOD_NS) == 0.0
    signals.values["V.Mode"] = 2.0
    assert ev.step(3 * PERIOD_NS) == 1.0


def test_names_as_written_and_each_resolved_once() -> None:
    e = parse_expr("abs(A.x - B.y) < 5 and C.$valid == 1 or node:pt.jerk_mps3 > A.x + A.x", POS)
    assert e.names == frozenset({"A.x", "B.y", "C.$valid", "node:pt.jerk_mps3"})
    assert e.text.startswith("abs(A.x")
    assert e.pos == POS
    signals = Signals()
    e.bind(signals.resolve, signals.choices, PERIOD_NS)
    assert sorted(signals.resolved) == ["A.x", "B.y", "C.$valid", "node:pt.jerk_mps3"]


def test_expr_is_immutable() -> None:
    e = parse_expr("A.x", POS)
    with pytest.raises(dataclasses.FrozenInstanceError):
        e.text = "B.y"  # type: ignore[misc]


def test_der_of_a_ramp_is_its_slope() -> None:
    signals = Signals()
    ev = signals.bind("der(R.r)")
    slope = 2.5  # unit/s
    for k in range(200):
        t_ns = k * PERIOD_NS
        signals.values["R.r"] = 10.0 + slope * t_ns / 1e9
        got = ev.step(t_ns)
        assert got == (0.0 if k == 0 else pytest.approx(slope, abs=1e-9)), k
    # a late cycle (two periods): still the slope over the actual time step
    signals.values["R.r"] = 10.0 + slope * 201 * PERIOD_NS / 1e9
    assert ev.step(201 * PERIOD_NS) == pytest.approx(slope, abs=1e-9)


def test_filt_step_response_is_exact() -> None:
    signals = Signals()
    tau_s = 0.05
    ev = signals.bind(f"filt(R.r, {tau_s})")
    signals.values["R.r"] = 0.0
    assert ev.step(0) == 0.0
    signals.values["R.r"] = 1.0
    for k in range(1, 500):  # the step is seen from cycle 1: the response of a step at t = 0
        t_s = k * PERIOD_NS / 1e9
        assert ev.step(k * PERIOD_NS) == pytest.approx(1 - math.exp(-t_s / tau_s), abs=1e-9), k
    # a cycle of 3 periods: the same exact discretisation over the longer step
    y = ev.step(499 * PERIOD_NS)
    expected = 1 - (1 - y) * math.exp(-0.003 / tau_s)
    assert ev.step(502 * PERIOD_NS) == pytest.approx(expected, abs=1e-12)


def test_filt_starts_at_the_first_value_and_reset_restarts_it() -> None:
    signals = Signals()
    ev = signals.bind("filt(A.x, 1) + der(A.x)")
    assert ev.step(0) == 3.0
    signals.values["A.x"] = 5.0
    first = ev.step(PERIOD_NS)
    assert first == pytest.approx(3.0 + 2.0 * -math.expm1(-1e-3) + 2.0 / 1e-3)
    ev.reset()
    assert ev.step(10 * PERIOD_NS) == 5.0  # filt at the first value again, der 0


def test_same_time_twice_changes_nothing_and_going_back_is_an_error() -> None:
    signals = Signals()
    ev = signals.bind("der(R.r)")
    ev.step(0)
    signals.values["R.r"] = 1.0
    assert ev.step(PERIOD_NS) == pytest.approx(1000.0)
    assert ev.step(PERIOD_NS) == pytest.approx(1000.0)
    assert ev.step(2 * PERIOD_NS) == 0.0
    with pytest.raises(ValueError, match="back in time"):
        ev.step(PERIOD_NS)


def test_state_updates_even_where_and_does_not_look() -> None:
    signals = Signals()
    ev = signals.bind("A.x > 100 and 0.5 < der(R.r) < 2 or der(filt(R.r, 0.01)) < -1e9")
    for k in range(50):  # left side false: der is never looked at, but must keep up
        signals.values["R.r"] = k * 1e-3
        assert ev.step(k * PERIOD_NS) == 0.0
    signals.values["A.x"] = 200.0
    signals.values["R.r"] = 50 * 1e-3
    assert ev.step(50 * PERIOD_NS) == 1.0  # slope 1/s > 0.5, not a jump from a stale value


def test_evaluators_of_one_expr_are_independent() -> None:
    signals = Signals()
    e = parse_expr("der(R.r)", POS)
    one = e.bind(signals.resolve, signals.choices, PERIOD_NS)
    two = e.bind(signals.resolve, signals.choices, PERIOD_NS)
    one.step(0)
    signals.values["R.r"] = 1.0
    assert one.step(PERIOD_NS) == pytest.approx(1000.0)
    assert two.step(PERIOD_NS) == 0.0  # its first step


# (text, column of the offending token (1-based, in the file), words the message has)
FORBIDDEN = [
    ("__import__('os')", 10, '"__"'),
    ("Msg.Sig.__class__", 18, '"__class__"'),
    ("A.__x", 12, '"__"'),
    ("x[0]", 10, "subscripts"),
    ("lambda: 1", 10, "lambdas"),
    ("open('f')", 10, 'unknown function "open"'),
    ("sqrt(A.x)", 10, 'unknown function "sqrt"'),
    ("(y := 1)", 11, "assignments (:=)"),
    ('f"{x}"', 10, "f-strings"),
    ("a.b.c.d", 14, "too many parts"),
    ("A.x.y", 14, "too many parts"),
    ("A.x <", 10, "bad expression"),
    ("A.x < < 1", 16, "bad expression"),
    ("A.x; B.y", 13, "bad expression"),
    ("A.x ** 2", 14, "operator not allowed"),
    ("A.x % 2", 14, "operator not allowed"),
    ("A.x // 2", 14, "operator not allowed"),
    ("A.x | 1", 14, "operator not allowed"),
    ("~A.x", 10, "operator not allowed"),
    ("A.x in B.y", 14, "comparison operator not allowed"),
    ("A.x is 1", 14, "comparison operator not allowed"),
    ("A.x if 1 else 0", 10, "conditional expressions"),
    ("[A.x]", 10, "lists"),
    ("(A.x, 1)", 10, "tuples"),
    ("{1: 2}", 10, "dicts"),
    ("[v for v in A.x]", 10, "comprehensions"),
    ("A.$foo", 12, 'unknown status "$foo"'),
    ("$valid", 10, "needs its message"),
    ("A.é", 12, "not allowed outside strings"),
    ("A.x\x00", 13, "control character"),
    ("'On' + 1", 10, "is a string"),
    ("abs('On')", 14, "is a string"),
    ("A.x < 'On'", 14, "only == and !="),
    ("'a' == 'b'", 10, "two strings"),
    ("'On' == A.x + 1", 10, "compared to a signal"),
    ("A.$valid == 'On'", 22, "compared to a signal"),
    ("'On'", 10, "a string alone"),
    ("abs", 10, 'function "abs" must be called'),
    ("x", 10, '"x" is not a signal'),
    ("node:pt", 10, "needs a port"),
    ("node:pt.$valid", 18, "no status"),
    ("A.node:pt", 12, "starts with node:"),
    ("True", 10, "not a number"),
    ("None", 10, "not a number"),
    ("1j", 10, "not a number"),
    ("b'x' == A.x", 10, "not a number"),
    ("1e999", 10, "out of range"),
    ("filt(A.x, -1)", 20, "positive number of seconds"),
    ("filt(A.x, 0)", 20, "positive number of seconds"),
    ("filt(A.x, B.y)", 20, "positive number of seconds"),
    ("filt(A.x)", 10, "takes 2 arguments"),
    ("der(A.x, 1)", 10, "takes 1 argument"),
    ("abs()", 10, "takes 1 argument"),
    ("min(A.x)", 10, "at least 2 arguments"),
    ("abs(x=1)", 14, "no keyword arguments"),
    ("max(*A.x)", 14, "no *arguments"),
    ("Msg.Sig()", 10, "only functions can be called"),
    ("abs(A.x).real", 19, 'attribute ".real"'),
    ("", 10, "empty expression"),
    ("   ", 10, "empty expression"),
    ("-" * 150 + "1", 111, "nested more than"),
    ("(" * 300 + "1" + ")" * 300, 210, "bad expression"),
    ("A.x + " * 400 + "1", 10, "longer than 2000 characters"),
    ("(A.x +\n  B.y ** 2)", 7, "operator not allowed"),  # line 8, column 7
]


@pytest.mark.parametrize(("text", "col", "words"), FORBIDDEN, ids=[t[:30] for t, _, _ in FORBIDDEN])
def test_forbidden_input_is_one_line_with_its_position(text: str, col: int, words: str) -> None:
    with pytest.raises(SequenceError) as info:
        Signals().bind(text)
    message = str(info.value)
    line = 8 if "\n" in text else 7
    assert message.startswith(f"dir/a.seq.yaml:{line}:{col}: "), message
    assert words in message
    assert "\n" not in message and len(message) < 400
    assert info.value.__cause__ is None
    assert isinstance(info.value, ConfigError)


def test_bind_errors_name_the_position_and_what_is_known() -> None:
    signals = Signals()
    cases = [
        ("A.x + Z.q", "dir/a.seq.yaml:7:16: unknown signal \"Z.q\": no signal \"Z.q\" in this run"),
        ("V.Mode == 'Sport'", 'dir/a.seq.yaml:7:20: signal "V.Mode" has no choice "Sport" '
                              "(choices: Electric, Hybrid, Off)"),
        ("A.x == 'On'", 'dir/a.seq.yaml:7:17: signal "A.x" has no value table, so it cannot be '
                        'compared to "On"'),
        ("'On' == Z.q", 'dir/a.seq.yaml:7:18: unknown signal "Z.q": no signal "Z.q" in this run'),
    ]
    for text, message in cases:
        e = parse_expr(text, POS)  # parses: the signals are only known at bind
        with pytest.raises(SequenceError) as info:
            e.bind(signals.resolve, signals.choices, PERIOD_NS)
        assert str(info.value) == message


def test_unknown_position_and_later_lines() -> None:
    with pytest.raises(SequenceError, match=r"^a\.py: unknown function"):
        parse_expr("foo(1)", SourcePos("a.py"))
    with pytest.raises(SequenceError, match=r"^a\.py:3:2: unknown function"):
        parse_expr("(1 +\n foo(1))", SourcePos("a.py", 2, 40))
    with pytest.raises(SequenceError, match=r"^a\.py:2:44: unknown function"):
        parse_expr("1 + foo(1)", SourcePos("a.py", 2, 40))
    with pytest.raises(SequenceError, match=r"^a\.py:2:47: unknown function"):  # after a "é"
        parse_expr("'é' == V.Mode or foo(1)", SourcePos("a.py", 2, 30))


def test_module_never_executes_text() -> None:
    source = Path(expr_module.__file__).read_text(encoding="utf-8")
    tokens = list(tokenize.generate_tokens(io.StringIO(source).readline))
    names = {t.string for before, t in itertools.pairwise(tokens)
             if t.type == tokenize.NAME and before.string != "."}  # not attributes (re.compile)
    assert not names & {"eval", "exec", "compile", "__import__", "getattr", "globals", "vars",
                        "locals", "open", "__builtins__"}
    assert {"ast", "parse_expr"} <= names  # the test reads the real module


def test_step_returns_the_root_value_with_no_state() -> None:
    ev = Signals().bind("A.x")
    assert isinstance(ev, Evaluator)
    assert isinstance(ev.expr, Expr)
    assert [ev.step(t) for t in (5, 3, 9)] == [3.0, 3.0, 3.0]  # no state: time order is free
