"""Sequence files (rig/sequence/file.py): the loader, the grid, the runner, and the corpus of
malformed sequences, on the EMFS fuel loop in virtual time."""

from __future__ import annotations

import itertools
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pytest

from rig.log.reader import iter_messages
from rig.sequence.errors import SequenceError
from rig.sequence.file import (
    CaseResult,
    expand,
    find_sequences,
    load_sequence,
    run_case,
)
from rig.sequence.records import CaseRecord, StepRecord
from rig.sequence.verdict import Verdict
from rig.sinks import MemorySink

ROOT = Path(__file__).resolve().parents[1]
EMFS = ROOT / "configs" / "emfs_fuel.yaml"
CORPUS = ROOT / "tests" / "bad_input" / "sequences"
_channels = itertools.count()

FUEL = f"""\
name: fuel
rig: {EMFS}
tags: [emfs, fuel]
parameters:
  pla_deg: [30, 60]
  limit: [1.0, 0.001]
preconditions:
  - {{condition: "EMFS_Fuel.$valid == 1 and RIG_Operator.$valid == 1", timeout_s: 2}}
constraints:
  - {{name: no timeouts, condition: "stats.timeouts == 0"}}
  - {{name: no E2E errors, condition: "stats.e2e_errors == 0"}}
setup:
  - wait: 1.0
steps:
  - set: {{target: RIG_Operator.PowerLeverAngle, value: "{{pla_deg}}"}}
  - wait_until: {{condition: "DECU_Status.FuelFlowDemand > 100 and abs(EMFS_Fuel.FuelFlow - DECU_Status.FuelFlowDemand) < 5", timeout_s: 8}}
  - wait: 3
  - measure: {{name: tracking, kind: rms_error, over_s: 2, unit: PPH, high: "{{limit}}",
               actual: EMFS_Fuel.FuelFlow, reference: DECU_Status.FuelFlowDemand}}
    continue_on_fail: true
  - measure: {{name: "pla {{pla_deg}}", kind: value_at, unit: deg, equals: "{{pla_deg}}", tolerance: 0.01,
               value: "RIG_Operator.PowerLeverAngle"}}
teardown:
  - log: teardown ran
"""

FEATURES = f"""\
rig: {EMFS}
constraints:
  - {{name: no timeouts, condition: "stats.timeouts == 0"}}
setup:
  - wait: 1.0
steps:
  - name: feedback loss
    suspend:
      constraints: [no timeouts]
      steps:
        - fault: {{id: loss, kind: drop, message: EMFS_Fuel}}
        - wait_until: {{condition: 'DECU_Status.DECU_FaultCode == "FuelFlowFeedbackLost"', timeout_s: 0.5}}
        - clear: loss
        - wait: 0.5
  - wait_until: {{condition: "DECU_Status.DECU_FaultCode == 0", timeout_s: 1.0}}
  - name: never
    wait_until: {{condition: "DECU_Status.FuelFlowDemand > 5000", timeout_s: 0.05}}
    retry: 2
    continue_on_fail: true
  - call: {{sequence: sub/pla.seq.yaml, args: {{target_deg: 45}}}}
  - play: {{file: stim.csv, time: t, targets: {{pla: RIG_Operator.PowerLeverAngle}}}}
  - play: {{file: stim.csv, time: t, targets: {{pla: decu.pla_deg}}}}
  - wait: 0.5
  - log: after play
teardown:
  - log: teardown ran
"""

SUB = f"""\
rig: {EMFS}
parameters: {{target_deg: [30]}}
steps:
  - set: {{target: RIG_Operator.PowerLeverAngle, value: "{{target_deg}}"}}
  - wait: 0.1
  - measure: {{name: "pla {{target_deg}}", kind: value_at, equals: "{{target_deg}}", tolerance: 0.01,
               value: RIG_Operator.PowerLeverAngle}}
"""

STIM = "t,pla\n2.0,10\n2.5,40\n3.0,40\n"

STOPS = f"""\
rig: {EMFS}
steps:
  - wait_until: {{condition: "DECU_Status.FuelFlowDemand > 5000", timeout_s: 0.05}}
  - log: not reached
teardown:
  - log: teardown ran
  - wait: 0.1
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def run(path: Path, **kw: object) -> list[CaseResult]:
    return [run_case(plan, channel=f"seqfile{next(_channels)}", **kw)  # type: ignore[arg-type]
            for plan in expand(load_sequence(path))]


def steps_of(record: CaseRecord, kind: str) -> list[StepRecord]:
    return [s for s in record.steps if s.kind == kind]


def test_a_parameter_grid_gives_a_case_per_point_with_ids_verdicts_and_records(tmp_path: Path) -> None:
    path = write(tmp_path, "fuel.seq.yaml", FUEL)
    seq = load_sequence(path)
    assert seq.name == "fuel" and seq.tags == ("emfs", "fuel") and seq.rig == EMFS
    plans = expand(seq)
    assert [p.id for p in plans] == ["fuel[pla_deg=30,limit=1.0]", "fuel[pla_deg=30,limit=0.001]",
                                     "fuel[pla_deg=60,limit=1.0]", "fuel[pla_deg=60,limit=0.001]"]
    results = [run_case(p, channel=f"seqfile{next(_channels)}") for p in plans]
    verdicts = {r.record.id: r.record.verdict for r in results}
    assert verdicts == {plans[0].id: Verdict.PASS, plans[1].id: Verdict.FAIL,
                        plans[2].id: Verdict.PASS, plans[3].id: Verdict.FAIL}, [
        (s.name, s.verdict, s.message) for r in results for s in r.record.steps]
    for plan, result in zip(plans, results, strict=True):
        rec = result.record
        assert rec.params == {"pla_deg": _text(plan.params["pla_deg"]), "limit": _text(plan.params["limit"])}
        assert rec.tags == ("emfs", "fuel")
        assert [s.kind for s in rec.steps] == ["wait", "precondition", "set", "wait_until", "wait", "measure",
                                               "measure", "log"]
        by_name = {m.name: m for m in rec.measurements}
        pla = plan.params["pla_deg"]
        # the substituted number reached the bus, and the parameter named the measurement
        assert by_name[f"pla {pla}"].value == pytest.approx(pla) and by_name[f"pla {pla}"].verdict is Verdict.PASS
        tracking = by_name["tracking"]
        assert tracking.limits == f"x <= {plan.params['limit']:g}" and tracking.unit == "PPH"
        expected = Verdict.PASS if plan.params["limit"] == 1.0 else Verdict.FAIL
        assert tracking.verdict is expected  # continue_on_fail: the steps after it still ran
        assert by_name["no timeouts"].verdict is Verdict.PASS and by_name["no E2E errors"].verdict is Verdict.PASS
        assert rec.steps[-1].message == "teardown ran"
        # series of every signal the steps name, at the loop period over the whole case
        assert {"RIG_Operator.PowerLeverAngle", "EMFS_Fuel.FuelFlow", "DECU_Status.FuelFlowDemand"} <= set(result.series)
        flow = result.series["EMFS_Fuel.FuelFlow"]
        assert flow.unit == "PPH" and len(flow.t_s) == round(rec.duration_s * 1000)


def _text(value: object) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def test_two_runs_give_identical_records(tmp_path: Path) -> None:
    path = write(tmp_path, "fuel.seq.yaml", FUEL)
    a = [r.record for r in run(path)]
    b = [r.record for r in run(path)]
    assert a == b
    assert [m.value for r in a for m in r.measurements] == [m.value for r in b for m in r.measurements]


def test_fault_suspend_retry_call_play(tmp_path: Path) -> None:
    write(tmp_path, "sub/pla.seq.yaml", SUB)
    write(tmp_path, "stim.csv", STIM)
    path = write(tmp_path, "features.seq.yaml", FEATURES)
    (result,) = run(path)
    rec = result.record
    steps = [(s.kind, s.name, s.verdict, s.attempt) for s in rec.steps]
    # the fault acted (the DECU saw the feedback loss) while the constraint it breaks was suspended
    loss = next(s for s in rec.steps if s.kind == "wait_until" and "FuelFlowFeedbackLost" in s.name)
    assert loss.verdict is Verdict.PASS, steps
    assert [s.verdict for s in steps_of(rec, "fault") + steps_of(rec, "clear")] == [Verdict.PASS, Verdict.PASS]
    assert {m.name: m.verdict for m in rec.measurements}["no timeouts"] is Verdict.PASS
    # retry: 2 -> three attempts, each recorded with its number; continue_on_fail goes on
    never = [s for s in rec.steps if s.name == "never"]
    assert [(s.attempt, s.verdict) for s in never] == [(1, Verdict.FAIL), (2, Verdict.FAIL), (3, Verdict.FAIL)]
    assert rec.verdict is Verdict.FAIL  # a failed step never gives a passing case
    assert [s for s in rec.steps if s.verdict is not Verdict.PASS] == never
    # the called file's steps ran inline with its parameter from args
    pla = next(m for m in rec.measurements if m.name == "pla 45")
    assert pla.value == pytest.approx(45.0) and pla.verdict is Verdict.PASS
    # play: both targets followed the CSV (10 -> 40 over 0.5 s, then 40) for its 1 s
    plays = steps_of(rec, "play")
    assert [p.name for p in plays] == ["play stim.csv", "play stim.csv"]
    # a receiver sees the signal as last sent (RIG_Operator every 20 ms, 1 ms on the bus); the DECU
    # reads its forced input at its 10 ms step: each value is the CSV's at most that long before
    for play, name, hold_s in zip(plays, ["RIG_Operator.PowerLeverAngle", "decu.pla_deg"], [0.021, 0.011],
                                  strict=True):
        assert play.duration_s == pytest.approx(1.0)
        series = result.series[name]
        t0 = play.t_start_ns / 1e9
        for dt in (0.05, 0.1, 0.25, 0.45, 0.6, 0.9):
            got = _at(series.t_s, series.values, t0 + dt)
            assert _stim(dt - hold_s) - 0.01 <= got <= _stim(dt) + 0.01, (name, dt, got)
        # released at the end: the value set before (by the called file) again
        assert _at(series.t_s, series.values, t0 + 1.2) == pytest.approx(45.0, abs=0.01), name
    assert rec.steps[-2].message == "after play" and rec.steps[-1].message == "teardown ran"


def _stim(dt: float) -> float:
    """The CSV's pla [deg] at ``dt`` [s] after its first row."""
    return 10.0 + 60.0 * min(max(dt, 0.0), 0.5)


def _at(t_s: Sequence[float], values: Sequence[float], t: float) -> float:
    i = min(range(len(t_s)), key=lambda k: abs(t_s[k] - t))
    return float(values[i])


def test_a_failed_step_ends_the_steps_and_teardown_runs_once(tmp_path: Path) -> None:
    (result,) = run(write(tmp_path, "stops.seq.yaml", STOPS))
    rec = result.record
    assert rec.verdict is Verdict.FAIL
    assert [(s.kind, s.message) for s in rec.steps] == [
        ("wait_until", "not true within 0.05 s"), ("log", "teardown ran"), ("wait", "")]


def test_the_log_gets_the_sequence_and_the_records(tmp_path: Path) -> None:
    path = write(tmp_path, "stops.seq.yaml", STOPS)
    (plan,) = expand(load_sequence(path))
    sink = MemorySink()
    result = run_case(plan, channel=f"seqfile{next(_channels)}", log_path=tmp_path / "run.mcap", sinks=[sink])
    assert result.log_path == tmp_path / "run.mcap"
    assert sink.attachments == {"sequence/stops": STOPS.encode()}
    cases = [m for _, _, m in iter_messages(result.log_path, ["/test/cases"])]
    assert [c["case"] for c in cases] == ["stops"] and cases[0]["verdict"] == "fail"


def test_find_sequences(tmp_path: Path) -> None:
    a = write(tmp_path, "b/a.seq.yaml", STOPS)
    c = write(tmp_path, "c.seq.yaml", STOPS)
    write(tmp_path, "b/notes.yaml", "x: 1\n")
    assert find_sequences([tmp_path]) == [a, c]
    assert find_sequences([c, tmp_path / "b"]) == [a, c]
    with pytest.raises(SequenceError, match="no such sequence file"):
        find_sequences([tmp_path / "nowhere"])


# ------------------------------------------------------------------------------- the bad corpus
@dataclass(frozen=True)
class Bad:
    path: Path
    expect: str
    names: Path

    @classmethod
    def read(cls, path: Path) -> Bad:
        head: dict[str, str] = {}
        for line in path.read_bytes().decode("ascii", "replace").splitlines():
            m = re.fullmatch(r"# (expect|names): (.*)", line)
            if m is None:
                break
            head[m[1]] = m[2].strip()
        assert head.get("expect"), f"{path}: the first line must be '# expect: <substring>'"
        return cls(path, head["expect"], path.parent / head["names"] if "names" in head else path)


BAD = [Bad.read(p) for p in sorted(CORPUS.glob("*.seq.yaml"))]


def test_the_corpus_is_there() -> None:
    assert len(BAD) >= 60
    kinds = " ".join(b.expect for b in BAD)
    for what in ("unknown step kind", "unknown key", "unknown signal", "bad expression", "too many parts",
                 "unknown function", "expected a number", "missing key \"rig\"", "not found", "!!python/object",
                 "duplicate key", "unknown parameter", "call: sequence file"):
        assert what in kinds, what


@pytest.mark.parametrize("bad", BAD, ids=[b.path.name for b in BAD])
def test_a_malformed_sequence_is_one_line_naming_file_line_and_column(bad: Bad) -> None:
    sink = MemorySink()
    with pytest.raises(SequenceError) as err:
        for plan in expand(load_sequence(bad.path)):
            run_case(plan, channel=f"seqbad{next(_channels)}", sinks=[sink])
    text = str(err.value)
    assert "\n" not in text and "Traceback" not in text
    assert re.match(rf"{re.escape(str(bad.names))}:\d+:\d+: ", text), text
    assert bad.expect in text, text
    # errors found at binding come before the first cycle: nothing ran, nothing was sent
    assert not sink.test_records and not sink.frames


def test_corpus_positions_point_at_the_culprit() -> None:
    """A few positions checked by hand: the key, the placeholder, the token in the expression."""
    def pos(name: str) -> str:
        with pytest.raises(SequenceError) as err:
            for plan in expand(load_sequence(CORPUS / name)):
                run_case(plan, channel=f"seqbad{next(_channels)}")
        return str(err.value).split(": ", 1)[0].split(".seq.yaml:", 1)[1]

    # '  - wait_until: {condition: "EMFS_Fuel.FuelFlow.__class__ == 1", timeout_s: 1}' -> __class__
    assert pos("attribute_dunder.seq.yaml") == "4:49"
    # '  - set: {target: RIG_Operator.PowerLeverAngle, value: "{pla}"}' -> the "{" of {pla}
    assert pos("unknown_parameter.seq.yaml") == "5:57"
    # '  - wait_until: {condition: "EMFS_Fuel.Nope > 1", timeout_s: 1}' -> the signal, found at binding
    assert pos("unknown_signal.seq.yaml") == "4:30"
    assert pos("unknown_step.seq.yaml") == "4:5"


def test_a_substituted_expression_is_placed_where_it_is_written(tmp_path: Path) -> None:
    path = write(tmp_path, "shift.seq.yaml", f"rig: {EMFS}\nparameters: {{lvl: [123456789]}}\nsteps:\n"
                 '  - wait_until: {condition: "EMFS_Fuel.FuelFlow > {lvl} and EMFS_Fuel.Nope < 1", timeout_s: 1}\n')
    (plan,) = expand(load_sequence(path))
    with pytest.raises(SequenceError) as err:
        run_case(plan, channel=f"seqbad{next(_channels)}")
    line = '  - wait_until: {condition: "EMFS_Fuel.FuelFlow > {lvl} and EMFS_Fuel.Nope < 1", timeout_s: 1}'
    assert str(err.value).startswith(f"{path}:4:{line.index('EMFS_Fuel.Nope') + 1}: unknown signal")


NESTED = f"""\
rig: {EMFS}
parameters: {{pla: [20, 40]}}
params:
  operator:
    outputs:
      pla_deg: {{unit: deg, points: [[0, "{{pla}}"], [10, "{{pla}}"]]}}
      run: {{unit: "-", interpolate: step, points: [[0, 0], [1, 1]]}}
steps:
  - wait: 0.5
  - measure: {{name: pla, kind: value_at, equals: "{{pla}}", tolerance: 0.1, value: RIG_Operator.PowerLeverAngle}}
"""


def test_parameters_are_substituted_at_any_depth_of_node_params(tmp_path: Path) -> None:
    """A profile's points are lists in lists: ``points: [[0, "{pla}"]]`` gets the grid's value (before,
    the string reached the profile, which refused it: 'points must be [[t_s, value], ...]')."""
    results = run(write(tmp_path, "nested.seq.yaml", NESTED))
    assert [(r.record.id, r.record.verdict) for r in results] == [
        ("nested[pla=20]", Verdict.PASS), ("nested[pla=40]", Verdict.PASS)], [r.record for r in results]
    assert [r.record.measurements[0].value for r in results] == [pytest.approx(20.0), pytest.approx(40.0)]
