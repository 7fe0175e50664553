"""Online measurements (rig.sequence.measure) against hand-made signals, limits, specs and records."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from typing import TypeVar

import pytest

from rig.errors import RigError
from rig.sequence.errors import SequenceError, SourcePos
from rig.sequence.measure import (
    KINDS,
    Count,
    CycleStats,
    Limits,
    MaxError,
    Maximum,
    Mean,
    Measurement,
    MeasurementSpec,
    Minimum,
    Overshoot,
    PeakToPeak,
    RiseTime,
    Rms,
    RmsError,
    SettlingTime,
    TimeBetween,
    ValueAt,
    create,
)
from rig.sequence.records import NO_STEP, CaseRecord, MeasurementRecord, StepRecord
from rig.sequence.verdict import Verdict

PERIOD_NS = 1_000_000  # the 1 kHz loop
NAN = math.nan
POS = SourcePos("a.seq.yaml", 3, 7)
M = TypeVar("M", bound=Measurement)


def feed(m: M, values: Sequence[float], t0_ns: int = 0) -> M:
    """``m`` fed ``values``, one per loop cycle from ``t0_ns`` [ns]."""
    for k, value in enumerate(values):
        m.update(t0_ns + k * PERIOD_NS, value)
    return m


def sampled(f: Callable[[float], float], duration_s: float) -> list[float]:
    """``f(t)`` at every loop cycle from t = 0 to ``duration_s`` [s] inclusive."""
    n = round(duration_s * 1e9 / PERIOD_NS)
    return [f(k * PERIOD_NS / 1e9) for k in range(n + 1)]


def one_line_error(exc: pytest.ExceptionInfo[SequenceError]) -> str:
    text = str(exc.value)
    assert "\n" not in text
    assert isinstance(exc.value, RigError)
    return text


# ------------------------------------------------------------------------------ step responses

TAU_S = 0.1


def first_order(t: float) -> float:
    return 1.0 - math.exp(-t / TAU_S)


def second_order(zeta: float, wn: float) -> Callable[[float], float]:
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), underdamped."""
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    phi = math.acos(zeta)

    def y(t: float) -> float:
        return 1.0 - math.exp(-zeta * wn * t) / math.sqrt(1.0 - zeta * zeta) * math.sin(wd * t + phi)

    return y


# Linear interpolation between 1 ms samples of a curve with time constant 0.1 s errs by about
# dt^2 / (8 tau) ~ 1.3e-6 s per crossing; quantised to the loop period the error would reach 1e-3 s.
CROSSING_MARGIN_S = 1e-5


def test_rise_time_of_a_first_order_step_is_tau_ln9() -> None:
    m = feed(RiseTime(initial=0.0, final=1.0), sampled(first_order, 1.0))
    assert m.result() == pytest.approx(TAU_S * math.log(9.0), abs=CROSSING_MARGIN_S)
    assert m.note() == ""


def test_rise_time_of_a_falling_offset_step_and_other_fractions() -> None:
    falling = [30.0 - 20.0 * first_order(t) for t in (k / 1000 for k in range(1001))]  # 30 -> 10
    m = feed(RiseTime(initial=30.0, final=10.0), falling)
    assert m.result() == pytest.approx(TAU_S * math.log(9.0), abs=CROSSING_MARGIN_S)
    m = feed(RiseTime(initial=30.0, final=10.0, low_frac=0.05, high_frac=0.95), falling)
    assert m.result() == pytest.approx(TAU_S * math.log(0.95 / 0.05), abs=CROSSING_MARGIN_S)


def test_rise_time_within_one_cycle_is_interpolated() -> None:
    m = feed(RiseTime(initial=0.0, final=10.0), [0.0, 0.0, 10.0, 10.0])
    assert m.result() == pytest.approx(0.8e-3, abs=1e-12)  # 10 % .. 90 % of a 1 ms ramp


def test_rise_time_not_measurable() -> None:
    late = feed(RiseTime(initial=0.0, final=1.0), [0.5, 0.6, 1.0])
    assert math.isnan(late.result())
    assert "already past 10 % of the step" in late.note()
    slow = feed(RiseTime(initial=0.0, final=1.0), [0.0, 0.5, 0.8])
    assert math.isnan(slow.result())
    assert slow.note() == "never reached 90 % of the step"
    assert math.isnan(RiseTime(initial=0.0, final=1.0).result())
    holey = feed(RiseTime(initial=0.0, final=1.0), [0.0, NAN, 1.0])
    assert math.isnan(holey.result())
    assert holey.note() == "1 of 3 samples were NaN"


def test_settling_time_of_a_first_order_step_to_2_percent_is_tau_ln50() -> None:
    m = feed(SettlingTime(final=1.0, band_frac=0.02), sampled(first_order, 1.0))
    assert m.result() == pytest.approx(TAU_S * math.log(50.0), abs=CROSSING_MARGIN_S)
    # an offset step: the band is a fraction of the step with initial, of |final| without
    offset = [10.0 + 20.0 * first_order(t) for t in (k / 1000 for k in range(1001))]
    m = feed(SettlingTime(final=30.0, band_frac=0.02, initial=10.0), offset)
    assert m.result() == pytest.approx(TAU_S * math.log(50.0), abs=CROSSING_MARGIN_S)
    m = feed(SettlingTime(final=30.0, band_frac=0.02), offset)
    assert m.result() == pytest.approx(TAU_S * math.log(20.0 / 0.6), abs=CROSSING_MARGIN_S)


def test_settling_time_counts_the_last_exit_from_the_band() -> None:
    zeta, wn, band = 0.3, 10.0, 0.02
    y = second_order(zeta, wn)
    m = feed(SettlingTime(final=1.0, band_frac=band), sampled(y, 2.0))
    # reference: the last time |y - 1| > band on a 1 us grid
    last_out = max(k for k in range(2_000_001) if abs(y(k * 1e-6) - 1.0) > band) * 1e-6
    assert m.result() == pytest.approx(last_out, abs=1e-4)
    assert m.result() > 1.0  # well after the first entry into the band (~0.2 s)


def test_settling_time_edge_cases() -> None:
    assert feed(SettlingTime(final=1.0, band_frac=0.1), [1.0, 1.05, 0.95]).result() == 0.0
    late = feed(SettlingTime(final=1.0, band_frac=0.1), [0.0, 1.0, 0.5])
    assert math.isnan(late.result())
    assert late.note() == "outside the band 1 ± 0.1 at the window end"
    # from below to above the band between samples (not inside at a sample), then back in
    # through 1.1 two thirds into the third cycle: 2.667 ms after the start
    assert feed(SettlingTime(final=1.0, band_frac=0.1), [0.0, 0.5, 1.3, 1.0]).result() == pytest.approx(
        2e-3 + (1.3 - 1.1) / (1.3 - 1.0) * 1e-3, abs=1e-12
    )
    # in from below, half-way through the second cycle
    assert feed(SettlingTime(final=1.0, band_frac=0.1), [0.0, 0.8, 1.0, 1.0]).result() == pytest.approx(
        1e-3 + 0.5e-3, abs=1e-12
    )
    with pytest.raises(SequenceError) as exc:
        SettlingTime(final=0.0, band_frac=0.02)
    assert "band wider than 0" in one_line_error(exc)


def test_overshoot_of_a_second_order_step_matches_its_formula() -> None:
    for zeta in (0.2, 0.3, 0.5, 0.7):
        expected = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
        y = second_order(zeta, 10.0)
        m = feed(Overshoot(initial=0.0, final=1.0), sampled(y, 2.0))
        # sampling the peak at 1 ms misses it by at most wn^2 dt^2 / 8 of the step ~ 1e-3 %
        assert m.result() == pytest.approx(expected, abs=0.01), zeta
        falling = feed(Overshoot(initial=5.0, final=3.0), [5.0 - 2.0 * v for v in sampled(y, 2.0)])
        assert falling.result() == pytest.approx(expected, abs=0.01), zeta


def test_overshoot_of_a_first_order_step_is_zero() -> None:
    assert feed(Overshoot(initial=0.0, final=1.0), sampled(first_order, 1.0)).result() == 0.0
    assert math.isnan(Overshoot(initial=0.0, final=1.0).result())


# ---------------------------------------------------------------------------- window statistics

SAMPLES = [3.0, -1.0, 4.0, 1.0, -5.0, 9.0, 2.0, 6.0]


def test_min_max_peak_to_peak_mean_rms_by_hand() -> None:
    assert feed(Minimum(), SAMPLES).result() == -5.0
    assert feed(Maximum(), SAMPLES).result() == 9.0
    assert feed(PeakToPeak(), SAMPLES).result() == 14.0
    assert feed(Mean(), SAMPLES).result() == pytest.approx(19.0 / 8.0, rel=1e-15)
    assert feed(Rms(), SAMPLES).result() == pytest.approx(math.sqrt(173.0 / 8.0), rel=1e-15)
    assert feed(ValueAt(), SAMPLES).result() == 6.0


@pytest.mark.parametrize("cls", [ValueAt, Minimum, Maximum, PeakToPeak, Mean, Rms])
def test_statistics_without_samples_or_with_nan(cls: type[Measurement]) -> None:
    empty = cls()
    assert math.isnan(empty.result())
    assert empty.note() == "no sample in the window"
    holey = feed(cls(), [*SAMPLES[:3], NAN, *SAMPLES[3:]] if cls is not ValueAt else [1.0, NAN])
    assert math.isnan(holey.result())
    assert "NaN" in holey.note()
    assert Limits(low=-100.0, high=100.0).check(holey.result()) is Verdict.FAIL


def test_errors_between_two_signals() -> None:
    reference = [1.0, 2.0, 3.0, 4.0]
    actual = [1.1, 1.8, 3.3, 4.0]
    rms, worst = RmsError(), MaxError()
    for k, (a, r) in enumerate(zip(actual, reference, strict=True)):
        rms.update(k * PERIOD_NS, a, r)
        worst.update(k * PERIOD_NS, a, r)
    assert rms.result() == pytest.approx(math.sqrt((0.01 + 0.04 + 0.09) / 4.0), rel=1e-12)
    assert worst.result() == pytest.approx(0.3, rel=1e-12)
    worst.update(4 * PERIOD_NS, NAN, 1.0)
    assert math.isnan(worst.result())


def test_count_sums_the_increments() -> None:
    assert feed(Count(), [1.0, 0.0, 0.0, 2.0, 1.0]).result() == 4.0
    assert Count().result() == 0.0  # no event in an empty window
    assert math.isnan(feed(Count(), [1.0, NAN]).result())


def test_time_between_two_conditions() -> None:
    m = TimeBetween()
    for k in range(1000):
        a = 1.0 if k >= 100 else 0.0
        b = 1.0 if k == 50 or k >= 350 else 0.0  # b before a does not count
        m.update(k * PERIOD_NS, a, b)
    assert m.result() == pytest.approx(0.25, abs=1e-15)
    same = TimeBetween()
    same.update(0, 0.0, 1.0)
    same.update(PERIOD_NS, 1.0, 1.0)
    assert same.result() == 0.0
    never = TimeBetween()
    never.update(0, NAN, 1.0)  # a NaN condition does not hold
    assert math.isnan(never.result())
    assert never.note() == "the start condition never held"
    never.update(PERIOD_NS, 1.0, 0.0)
    assert never.note() == "the end condition never held after the start condition"


def test_cycle_stats_from_an_alive_counter() -> None:
    changes_ms = {10: 1, 20: 2, 31: 3, 40: 4, 50: 5}  # counter value from that cycle on
    counter, values = 0.0, []
    for k in range(60):
        counter = float(changes_ms.get(k, counter))
        values.append(counter)
    stats = {stat: feed(CycleStats(stat=stat), values).result() for stat in ("mean", "min", "max", "jitter", "std")}
    # periods 10, 11, 9, 10 ms
    assert stats == {
        "mean": 0.010,
        "min": 0.009,
        "max": 0.011,
        "jitter": 0.002,
        "std": pytest.approx(math.sqrt(0.5) * 1e-3, rel=1e-12),
    }
    m = feed(CycleStats(), values)
    assert m.periods == 4
    assert m.max_s == 0.011


def test_cycle_stats_without_frames() -> None:
    frozen = feed(CycleStats(), [7.0] * 100)
    assert math.isnan(frozen.result())
    assert frozen.note() == "the value never changed (no frame seen)"
    once = feed(CycleStats(stat="max"), [7.0] * 50 + [8.0] * 50)
    assert math.isnan(once.result())
    assert once.note() == "the value changed only once (no complete period)"
    gaps = feed(CycleStats(), [0.0, NAN, 1.0, NAN, 2.0])  # NaN: no value, skipped
    assert gaps.result() == pytest.approx(2e-3, abs=1e-15)
    with pytest.raises(SequenceError) as exc:
        CycleStats(stat="median", pos=POS)
    assert one_line_error(exc) == (
        "a.seq.yaml:3:7: cycle_stats: Expected \"stat\" one of mean, min, max, jitter, std, but got 'median'."
    )


PARAMS: dict[str, dict[str, object]] = {
    "rise_time": {"initial": 0.0, "final": 1.0},
    "settling_time": {"final": 1.0},
    "overshoot": {"initial": 0.0, "final": 1.0},
}


@pytest.mark.parametrize("kind", list(KINDS))
def test_update_keeps_constant_memory(kind: str) -> None:
    """No kind keeps a list of the window: after many cycles every attribute is still a scalar."""
    m = create(kind, PARAMS.get(kind, {}))
    assert type(m) is KINDS[kind]
    before = sorted(vars(m))
    y = second_order(0.3, 10.0)
    for k in range(5000):
        inputs = [y(k * 1e-3) + i for i in range(len(m.inputs))]
        m.update(k * PERIOD_NS, *inputs)
    assert sorted(vars(m)) == before
    for name, value in vars(m).items():
        assert value is None or isinstance(value, int | float | str), (kind, name, value)
    assert isinstance(m.result(), float)


# -------------------------------------------------------------------------------------- limits


def test_limits_check() -> None:
    both = Limits(low=0.0, high=5.0)
    assert [both.check(v) for v in (-0.1, 0.0, 2.0, 5.0, 5.1)] == [
        Verdict.FAIL, Verdict.PASS, Verdict.PASS, Verdict.PASS, Verdict.FAIL,
    ]
    assert both.check(NAN) is Verdict.FAIL
    assert both.check(math.inf) is Verdict.FAIL
    assert Limits(low=0).check(1e300) is Verdict.PASS
    assert Limits(high=0).check(1e-300) is Verdict.FAIL
    recorded = Limits()
    assert not recorded.bounded
    assert recorded.check(-1e9) is Verdict.PASS
    assert recorded.check(NAN) is Verdict.FAIL
    near = Limits(equals=1.0, tolerance=0.1)
    assert [near.check(v) for v in (0.89, 0.9, 1.1, 1.11)] == [Verdict.FAIL, Verdict.PASS, Verdict.PASS, Verdict.FAIL]
    exact = Limits(equals=800)
    assert exact.check(800.0) is Verdict.PASS
    assert exact.check(800.0001) is Verdict.FAIL


def test_limits_describe() -> None:
    assert Limits(low=0, high=5).describe() == "0 <= x <= 5"
    assert Limits(low=0).describe() == "x >= 0"
    assert Limits(high=7.5 * 1.1).describe() == "x <= 8.25"
    assert Limits(equals=1.26, tolerance=1.26 * 0.15).describe() == "== 1.26 ± 0.189"
    assert Limits(equals=800).describe() == "== 800"
    assert Limits().describe() == ""


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"low": 5, "high": 1}, 'Expected "low" less than or equal to "high" (1), but got 5.'),
        ({"low": 0, "equals": 1}, 'Expected either "equals" or "low"/"high", but got both (equals 1).'),
        ({"equals": 1, "tolerance": -0.1}, 'Expected "tolerance" greater than or equal to 0, but got -0.1.'),
        ({"high": 1, "tolerance": 0.1}, 'Expected "tolerance" only with "equals", but got tolerance 0.1 without it.'),
        ({"low": NAN}, 'Expected "low" a finite number, but got nan.'),
        ({"high": "5"}, "Expected \"high\" a finite number, but got '5'."),
        ({"equals": True}, 'Expected "equals" a finite number, but got True.'),
    ],
)
def test_bad_limits_are_one_line_errors(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(SequenceError) as exc:
        Limits(**kwargs, pos=POS)  # type: ignore[arg-type]
    assert one_line_error(exc) == f"a.seq.yaml:3:7: limits: {message}"
    with pytest.raises(SequenceError) as exc:
        Limits(**kwargs)  # type: ignore[arg-type]
    assert one_line_error(exc) == f"limits: {message}"


# ------------------------------------------------------------------------- parameters, create


@pytest.mark.parametrize(
    ("kind", "params", "message"),
    [
        ("rise_tme", {}, "measurement: Expected kind one of value_at, min, max, peak_to_peak, mean, rms, "
         "time_between, rise_time, settling_time, overshoot, rms_error, max_error, count, cycle_stats, "
         'but got "rise_tme".'),
        ("rise_time", {"final": 1.0}, 'rise_time: Expected parameter "initial", but it is missing.'),
        ("rise_time", {"initial": 0, "final": 1, "tau": 2},
         'rise_time: Expected parameters initial, final, low_frac, high_frac, but got "tau".'),
        ("max", {"initial": 0}, 'max: Expected parameters none, but got "initial".'),
        ("rise_time", {"initial": "zero", "final": 1}, "rise_time: Expected \"initial\" a finite number, but got 'zero'."),
        ("rise_time", {"initial": 1, "final": 1}, 'rise_time: Expected "final" different from "initial" (1), but got 1.'),
        ("rise_time", {"initial": 0, "final": 1, "low_frac": 0.9, "high_frac": 0.1},
         'rise_time: Expected 0 <= "low_frac" < "high_frac" <= 1, but got low_frac 0.9 and high_frac 0.1.'),
        ("overshoot", {"initial": 2, "final": 2}, 'overshoot: Expected "final" different from "initial" (2), but got 2.'),
        ("settling_time", {"final": 1, "band_frac": -0.02}, "settling_time: Expected a band wider than 0, but got "
         'band_frac -0.02 of 1 (|final|; give "initial" for a step to 0).'),
    ],
)
def test_bad_measurements_are_one_line_errors(kind: str, params: dict[str, object], message: str) -> None:
    with pytest.raises(SequenceError) as exc:
        create(kind, params, POS)
    assert one_line_error(exc) == f"a.seq.yaml:3:7: {message}"


def test_create_passes_parameters() -> None:
    m = create("rise_time", {"initial": 0, "final": 2, "low_frac": 0.2, "high_frac": 0.8})
    feed(m, [0.0, 0.0, 2.0])
    assert m.result() == pytest.approx(0.6e-3, abs=1e-12)
    assert [KINDS[k].inputs for k in ("max", "time_between", "rms_error")] == [
        ("value",), ("a", "b"), ("actual", "reference"),
    ]


# --------------------------------------------------------------------------- specs and records


def test_spec_units() -> None:
    assert MeasurementSpec("t", "rise_time").unit == "s"
    assert MeasurementSpec("os", "overshoot").unit == "%"
    assert MeasurementSpec("n", "cycle_stats", "s").unit == "s"
    assert MeasurementSpec("v", "max", "m/s^3").unit == "m/s^3"
    with pytest.raises(SequenceError) as exc:
        MeasurementSpec("t", "rise_time", "ms", pos=POS)
    assert one_line_error(exc) == 'a.seq.yaml:3:7: measurement "t": Expected unit "s" for kind rise_time, but got "ms".'
    with pytest.raises(SequenceError) as exc:
        MeasurementSpec("t", "median", pos=POS)
    assert one_line_error(exc).startswith('a.seq.yaml:3:7: measurement "t": Expected kind one of value_at, min,')
    with pytest.raises(SequenceError) as exc:
        MeasurementSpec(" ", "max")
    assert one_line_error(exc) == "measurement: Expected a name (printable, not empty), but got ' '."


def test_spec_judges_a_measurement_into_a_record() -> None:
    spec = MeasurementSpec("jerk_peak", "max", "m/s^3", Limits(high=8.25), "peak jerk during the start")
    m = feed(Maximum(), [1.0, 9.0, 2.0])
    rec = spec.judge(m.result(), t_start_ns=0, t_end_ns=2 * PERIOD_NS, step=3, message=m.note())
    assert rec == MeasurementRecord("jerk_peak", 9.0, "m/s^3", "x <= 8.25", Verdict.FAIL, 0, 2_000_000, 3, "")
    ok = spec.judge(8.25, t_start_ns=5, t_end_ns=5)
    assert ok.verdict is Verdict.PASS
    assert ok.step == NO_STEP


def test_records_to_json_is_plain_strict_json() -> None:
    spec = MeasurementSpec("rise", "rise_time", limits=Limits(high=0.5))
    m = feed(RiseTime(initial=0.0, final=1.0), [0.0, 0.5])
    meas = spec.judge(m.result(), t_start_ns=0, t_end_ns=PERIOD_NS, step=0, message=m.note())
    assert meas.verdict is Verdict.FAIL
    assert meas.to_json() == {
        "name": "rise", "value": None, "unit": "s", "limits": "x <= 0.5", "verdict": "fail",
        "t_start_ns": 0, "t_end_ns": 1_000_000, "step": 0, "message": "never reached 90 % of the step",
    }
    step = StepRecord("c[x=1]", 0, "step torque", "measure", Verdict.FAIL, 0, 1_500_000_000, 2, "rise too slow", (meas,))
    assert step.duration_s == 1.5
    params = {"x": "1"}
    case = CaseRecord("c[x=1]", "c", params, ("smoke",), Verdict.FAIL, 0, 2_000_000_000, (step,), (meas,), "")
    params["x"] = "2"  # the record keeps its own copy
    doc = case.to_json()
    assert doc["case"] == doc["id"] == "c[x=1]"
    assert doc["params"] == {"x": "1"}
    assert doc["tags"] == ["smoke"]
    assert doc["verdict"] == "fail"
    assert doc["steps"][0]["attempt"] == 2
    assert doc["steps"][0]["measurements"] == [meas.to_json()]
    assert doc["measurements"] == [meas.to_json()]
    assert case.duration_s == 2.0
    json.dumps(doc, allow_nan=False)  # strict JSON: no NaN anywhere
