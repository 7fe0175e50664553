"""``rig test``: exit codes, per-case lines, the verdict table, -k/--tag, logs, JUnit and HTML.

The first part runs the command on a fake ``rig.sequence.file`` (hand-made records, so every
verdict and error path is reachable quickly); the second runs real sequences over
configs/emfs_fuel.yaml, in-process and as ``python -m rig test`` (including Ctrl-C).
"""

from __future__ import annotations

import io
import itertools
import re
import signal
import subprocess
import sys
import time
import types
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from rig.cli import main
from rig.cli.test import EXIT_OF_VERDICT, CaseOutcome, KeywordExpr, exit_code, log_names
from rig.errors import BusError
from rig.sequence.errors import SequenceError, SourcePos
from rig.sequence.records import NO_STEP, CaseRecord, MeasurementRecord, StepRecord
from rig.sequence.report import SeriesData
from rig.sequence.verdict import Verdict, combine

ROOT = Path(__file__).resolve().parents[1]
S = 1_000_000_000


# ---------------------------------------------------------------------- a fake rig.sequence.file
@dataclass(frozen=True)
class FakeSequence:
    path: Path


@dataclass(frozen=True)
class FakePlan:
    id: str
    name: str
    params: Mapping[str, Any]
    tags: tuple[str, ...]
    sequence: FakeSequence


@dataclass(frozen=True)
class FakeResult:
    record: CaseRecord
    log_path: Path | None
    series: Mapping[str, SeriesData]


def record(case_id: str, verdict: Verdict, *, error: str = "", failed: str = "") -> CaseRecord:
    """A case with one step and a measurement; ``failed`` names a measurement that broke its limit."""
    ok = MeasurementRecord("demand", 320.0, "PPH", "319.5 <= x <= 320.5", Verdict.PASS, S, S, 0)
    ms = (ok,) if not failed else (ok, MeasurementRecord(failed, 0.42, "PPH", "x <= 0.001", Verdict.FAIL, S, 2 * S, 0))
    step = StepRecord(case_id, 0, "measure", "measure", combine(m.verdict for m in ms), S, 2 * S, 1, "", ms)
    return CaseRecord(case_id, case_id.split("[")[0], {}, ("fuel",), verdict, 0, 2 * S, (step,), ms, error)


Behaviour = Callable[[FakePlan, Mapping[str, Any]], FakeResult]


@dataclass
class FakeFile:
    """``rig.sequence.file`` with ``files`` (path -> case ids, tags) and ``behaviour`` per case id."""

    files: dict[str, list[tuple[str, tuple[str, ...]]]]
    behaviour: dict[str, Behaviour]
    calls: list[tuple[str, dict[str, Any]]] = field(default_factory=list)
    broken: dict[str, str] = field(default_factory=dict)  # path -> SequenceError text

    def module(self) -> types.ModuleType:
        mod = types.ModuleType("rig.sequence.file")
        mod.find_sequences = lambda paths: [Path(p) for p in paths if str(p) in self.files]  # type: ignore[attr-defined]
        mod.load_sequence = self.load  # type: ignore[attr-defined]
        mod.expand = self.expand  # type: ignore[attr-defined]
        mod.run_case = self.run_case  # type: ignore[attr-defined]
        return mod

    def load(self, path: Path) -> FakeSequence:
        if str(path) in self.broken:
            raise SequenceError(SourcePos(str(path), 3, 5), self.broken[str(path)])
        return FakeSequence(path)

    def expand(self, seq: FakeSequence) -> list[FakePlan]:
        return [FakePlan(i, i.split("[")[0], {}, tags, seq) for i, tags in self.files[str(seq.path)]]

    def run_case(self, plan: FakePlan, **kw: Any) -> FakeResult:
        self.calls.append((plan.id, kw))
        return self.behaviour[plan.id](plan, kw)


def returns(verdict: Verdict, **kw: str) -> Behaviour:
    def run(plan: FakePlan, options: Mapping[str, Any]) -> FakeResult:
        log = options["log_path"] or None
        if log:
            Path(log).write_bytes(b"mcap")
        series = {"EMFS_Fuel.FuelFlow": SeriesData([0.0, 1.0, 2.0], [0.0, 320.0, 320.0], "PPH")}
        return FakeResult(record(plan.id, verdict, **kw), log, series)
    return run


def raises(exc: BaseException) -> Behaviour:
    def run(plan: FakePlan, options: Mapping[str, Any]) -> FakeResult:
        raise exc
    return run


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[..., FakeFile]]:
    def make(files: dict[str, list[tuple[str, tuple[str, ...]]]], behaviour: dict[str, Behaviour]) -> FakeFile:
        f = FakeFile(files, behaviour)
        monkeypatch.setitem(sys.modules, "rig.sequence.file", f.module())
        return f
    yield make


def two_cases(fake: Callable[..., FakeFile], a: Behaviour, b: Behaviour) -> FakeFile:
    return fake({"fuel.seq.yaml": [("fuel[pla=30]", ("fuel",)), ("fuel[pla=60]", ("fuel", "slow"))]},
                {"fuel[pla=30]": a, "fuel[pla=60]": b})


# ---------------------------------------------------------------------- exit codes and output
def test_pass_and_fail_exit_1_with_lines_table_junit_and_report(
        fake: Callable[..., FakeFile], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = two_cases(fake, returns(Verdict.PASS), returns(Verdict.FAIL, failed="flow error"))
    junit, report = tmp_path / "out.xml", tmp_path / "out.html"
    code = main(["test", "fuel.seq.yaml", "--junit", str(junit), "--report", str(report),
                 "--role", "plant", "--bus", "local:x", "--clock", "virtual"])
    out = capsys.readouterr().out
    assert code == 1
    lines = out.splitlines()
    assert lines[0].startswith("PASS") and "fuel[pla=30]" in lines[0] and "(2.000 s)" in lines[0]
    assert lines[1].startswith("FAIL") and "fuel[pla=60]" in lines[1]
    assert lines[2].strip() == "flow error = 0.42 PPH, limits x <= 0.001: fail"
    assert "\033[" not in out  # not a tty: no colour
    table = out[out.index("\ncase "):]
    assert "fuel[pla=60]  fail" in table and "flow error = 0.42 PPH, limits x <= 0.001" in table
    assert "2 cases: 1 pass, 1 fail: FAIL" in table
    # options reach run_case
    assert [c[0] for c in f.calls] == ["fuel[pla=30]", "fuel[pla=60]"]
    assert f.calls[0][1] == {"roles": ["plant"], "bus": "local:x", "clock": "virtual", "log_path": False, "sinks": []}
    suite = ET.parse(junit).getroot()
    cases = {c.get("name"): c for c in suite.iter("testcase")}
    assert set(cases) == {"fuel[pla=30]", "fuel[pla=60]"}
    assert cases["fuel[pla=30]"].find("failure") is None
    failure = cases["fuel[pla=60]"].find("failure")
    assert failure is not None and "0.42" in (failure.get("message") or "")
    html = report.read_text()
    assert "fuel[pla=60]" in html and "flow error" in html and "data:image/png;base64," in html
    assert f"junit: {junit}" in out and f"report: {report}" in out


@pytest.mark.parametrize(("verdicts", "expected"), [
    ((Verdict.PASS, Verdict.PASS), 0),
    ((Verdict.PASS, Verdict.SKIPPED), 0),
    ((Verdict.PASS, Verdict.INCONCLUSIVE), 1),
    ((Verdict.ERROR, Verdict.FAIL), 3),
])
def test_exit_code_follows_the_worst_verdict(fake: Callable[..., FakeFile], capsys: pytest.CaptureFixture[str],
                                             verdicts: tuple[Verdict, Verdict], expected: int) -> None:
    two_cases(fake, returns(verdicts[0]), returns(verdicts[1], error="boom" if verdicts[1] is Verdict.ERROR else ""))
    assert main(["test", "fuel.seq.yaml"]) == expected
    capsys.readouterr()


def test_exit_code_of_every_combination() -> None:
    for combo in itertools.product(list(Verdict), repeat=2):
        outcomes = [CaseOutcome(record(f"c{i}", v)) for i, v in enumerate(combo)]
        code = exit_code(outcomes)
        assert code == EXIT_OF_VERDICT[combine(combo)]
        if Verdict.FAIL in combo or Verdict.INCONCLUSIVE in combo:
            assert code != 0
        assert (code == 130) == (Verdict.ABORTED in combo)
        assert exit_code([*outcomes, CaseOutcome(record("m", Verdict.ERROR), malformed=True)]) == (
            130 if Verdict.ABORTED in combo else 2)


def test_a_rig_error_is_an_error_case_exit_3_and_the_run_goes_on(
        fake: Callable[..., FakeFile], capsys: pytest.CaptureFixture[str]) -> None:
    f = two_cases(fake, raises(BusError("socketcan:vcan9: no such device")), returns(Verdict.PASS))
    assert main(["test", "fuel.seq.yaml"]) == 3
    out = capsys.readouterr().out
    assert [c[0] for c in f.calls] == ["fuel[pla=30]", "fuel[pla=60]"]
    assert "ERROR" in out and "BusError: socketcan:vcan9: no such device" in out
    assert "1 error, 1 pass" in out or "1 pass, 1 error" in out


def test_a_sequence_that_cannot_be_bound_is_exit_2(fake: Callable[..., FakeFile], capsys: pytest.CaptureFixture[str]) -> None:
    bad = SequenceError(SourcePos("fuel.seq.yaml", 9, 14), 'unknown signal "EMFS_Fuel.Nope"')
    two_cases(fake, raises(bad), returns(Verdict.FAIL, failed="x"))
    assert main(["test", "fuel.seq.yaml"]) == 2
    assert 'fuel.seq.yaml:9:14: unknown signal "EMFS_Fuel.Nope"' in capsys.readouterr().out


def test_a_malformed_file_runs_nothing_and_is_one_line_exit_2(
        fake: Callable[..., FakeFile], capsys: pytest.CaptureFixture[str]) -> None:
    f = fake({"good.seq.yaml": [("good", ())], "bad.seq.yaml": [("bad", ())]}, {"good": returns(Verdict.PASS)})
    f.broken["bad.seq.yaml"] = 'unknown step "wiat" (steps: set, wait, ...)'
    assert main(["test", "good.seq.yaml", "bad.seq.yaml"]) == 2
    cap = capsys.readouterr()
    assert f.calls == [] and cap.out == ""
    assert cap.err == 'rig: error: bad.seq.yaml:3:5: unknown step "wiat" (steps: set, wait, ...)\n'


def test_aborted_case_stops_the_run_exit_130_and_is_in_the_junit(
        fake: Callable[..., FakeFile], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = fake({"a.seq.yaml": [("a1", ()), ("a2", ()), ("a3", ())]},
             {"a1": returns(Verdict.PASS), "a2": raises(KeyboardInterrupt()), "a3": returns(Verdict.PASS)})
    junit = tmp_path / "j.xml"
    assert main(["test", "a.seq.yaml", "--junit", str(junit)]) == 130
    out = capsys.readouterr().out
    assert [c[0] for c in f.calls] == ["a1", "a2"]
    assert "ABORTED" in out and "1 case not run" in out
    cases = {c.get("name"): c for c in ET.parse(junit).getroot().iter("testcase")}
    assert set(cases) == {"a1", "a2"}
    error = cases["a2"].find("error")
    assert error is not None and error.get("type") == "aborted"


def test_an_aborted_record_stops_the_run_too(fake: Callable[..., FakeFile], capsys: pytest.CaptureFixture[str]) -> None:
    f = two_cases(fake, returns(Verdict.ABORTED, error="aborted (SIGINT)"), returns(Verdict.PASS))
    assert main(["test", "fuel.seq.yaml"]) == 130
    assert [c[0] for c in f.calls] == ["fuel[pla=30]"]
    capsys.readouterr()


# ---------------------------------------------------------------------- selection
@pytest.mark.parametrize(("expr", "chosen"), [
    ("uel[pla=3", ["fuel[pla=30]"]),
    ("pla=30", ["fuel[pla=30]", "other[pla=30]"]),
    ("PLA", ["fuel[pla=30]", "fuel[pla=60]", "other[pla=30]"]),
    ("not 60", ["fuel[pla=30]", "other[pla=30]"]),
    ("fuel and not 30", ["fuel[pla=60]"]),
    ("other or 60", ["fuel[pla=60]", "other[pla=30]"]),
    ("(other or fuel) and not (60 or other)", ["fuel[pla=30]"]),
])
def test_k_selects_case_ids(fake: Callable[..., FakeFile], capsys: pytest.CaptureFixture[str],
                            expr: str, chosen: list[str]) -> None:
    ids = ["fuel[pla=30]", "fuel[pla=60]", "other[pla=30]"]
    f = fake({"f.seq.yaml": [(i, ()) for i in ids[:2]], "o.seq.yaml": [(ids[2], ())]},
             {i: returns(Verdict.PASS) for i in ids})
    assert main(["test", "f.seq.yaml", "o.seq.yaml", "-k", expr]) == 0
    assert [c[0] for c in f.calls] == chosen
    capsys.readouterr()


@pytest.mark.parametrize(("expr", "message"), [
    ("a and", 'rig: error: -k "a and": Expected a word or "(" at the end, but got nothing.'),
    ("(a or b", 'rig: error: -k "(a or b": Expected ")", but got the end.'),
    ("a b", 'rig: error: -k "a b": Expected "and", "or" or the end, but got "b".'),
    ("or a", 'rig: error: -k "or a": Expected a word or "(", but got "or".'),
    ("zzz", 'rig: error: -k "zzz": no case of the 2 found matches.'),
])
def test_bad_or_empty_selection_is_one_line_exit_2(fake: Callable[..., FakeFile], capsys: pytest.CaptureFixture[str],
                                                   expr: str, message: str) -> None:
    f = two_cases(fake, returns(Verdict.PASS), returns(Verdict.PASS))
    assert main(["test", "fuel.seq.yaml", "-k", expr]) == 2
    assert capsys.readouterr().err == message + "\n" and f.calls == []


def test_keyword_expr_matches_substrings_case_insensitively() -> None:
    assert KeywordExpr("Fuel and not slow").matches("FUEL[a=1]")
    assert not KeywordExpr("fuel and not slow").matches("fuel_slow")
    assert KeywordExpr("not not x").matches("x")


def test_tag_keeps_cases_with_any_given_tag(fake: Callable[..., FakeFile], capsys: pytest.CaptureFixture[str]) -> None:
    f = two_cases(fake, returns(Verdict.PASS), returns(Verdict.PASS))
    assert main(["test", "fuel.seq.yaml", "--tag", "slow"]) == 0
    assert [c[0] for c in f.calls] == ["fuel[pla=60]"]
    f.calls.clear()
    assert main(["test", "fuel.seq.yaml", "--tag", "slow", "--tag", "fuel", "-q"]) == 0
    assert [c[0] for c in f.calls] == ["fuel[pla=30]", "fuel[pla=60]"]
    assert main(["test", "fuel.seq.yaml", "--tag", "nope"]) == 2
    assert "--tag nope: no case of the 2 found matches." in capsys.readouterr().err


def test_quiet_prints_only_the_table(fake: Callable[..., FakeFile], capsys: pytest.CaptureFixture[str]) -> None:
    two_cases(fake, returns(Verdict.PASS), returns(Verdict.PASS))
    assert main(["test", "fuel.seq.yaml", "-q"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("case ") and lines[-1] == "2 cases: 2 pass: PASS" and len(lines) == 4


# ---------------------------------------------------------------------- files
def test_log_dir_gets_one_mcap_per_case_with_a_safe_name(
        fake: Callable[..., FakeFile], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ids = ["emfs fuel[pla=30, rate=1/2]", "emfs fuel[pla=30, rate=1?2]"]
    f = fake({"f.seq.yaml": [(i, ()) for i in ids]}, {i: returns(Verdict.PASS) for i in ids})
    logs = tmp_path / "logs" / "deep"
    assert main(["test", "f.seq.yaml", "--log-dir", str(logs)]) == 0
    assert [c[1]["log_path"] for c in f.calls] == [logs / "emfs_fuel_pla=30,_rate=1_2.mcap",
                                                   logs / "emfs_fuel_pla=30,_rate=1_2-2.mcap"]
    assert sorted(p.name for p in logs.iterdir()) == ["emfs_fuel_pla=30,_rate=1_2-2.mcap", "emfs_fuel_pla=30,_rate=1_2.mcap"]
    assert f"log: {logs / 'emfs_fuel_pla=30,_rate=1_2.mcap'}" in capsys.readouterr().out


def test_log_names() -> None:
    assert log_names(["a[x=1]", "../../etc/passwd", "", "A[X=1]"]) == ["a_x=1.mcap", "etc_passwd.mcap", "case.mcap", "A_X=1-2.mcap"]


def test_unwritable_outputs_and_bad_bus_are_refused_before_running(
        fake: Callable[..., FakeFile], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = two_cases(fake, returns(Verdict.PASS), returns(Verdict.PASS))
    assert main(["test", "fuel.seq.yaml", "--junit", str(tmp_path / "no" / "j.xml")]) == 2
    assert capsys.readouterr().err == f'rig: error: --junit: the directory "{tmp_path / "no"}" of "{tmp_path / "no" / "j.xml"}" does not exist.\n'
    assert main(["test", "fuel.seq.yaml", "--report", str(tmp_path)]) == 2
    assert "--report:" in capsys.readouterr().err
    assert main(["test", "fuel.seq.yaml", "--bus", "nosuchbus:x"]) == 2
    assert capsys.readouterr().err.startswith("rig: error: --bus: ")
    assert main(["test", "nothing_here"]) == 2
    assert capsys.readouterr().err == "rig: error: no *.seq.yaml found in nothing_here.\n"
    assert f.calls == []


def test_duplicate_case_ids_in_two_files_are_refused(fake: Callable[..., FakeFile], capsys: pytest.CaptureFixture[str]) -> None:
    f = fake({"a/x.seq.yaml": [("x", ())], "b/x.seq.yaml": [("x", ())]}, {"x": returns(Verdict.PASS)})
    assert main(["test", "a/x.seq.yaml", "b/x.seq.yaml"]) == 2
    assert 'case id "x" is given by both a/x.seq.yaml and b/x.seq.yaml' in capsys.readouterr().err and f.calls == []


def test_problems_name_failed_steps_without_measurements() -> None:
    from rig.cli.test import problems

    step = StepRecord("c", 1, "wait until EMFS_Fuel.FuelFlow > 300", "wait_until", Verdict.FAIL, S, 6 * S, 1,
                      "not true within 5 s")
    constraint = MeasurementRecord("no timeouts", 0.0, "", "stats.timeouts == 0 on every cycle", Verdict.FAIL,
                                   0, 6 * S, NO_STEP, "broke at t=2.010 s")
    rec = CaseRecord("c", "c", {}, (), Verdict.FAIL, 0, 6 * S, (step,), (constraint,))
    assert problems(rec) == [
        "no timeouts = 0, limits stats.timeouts == 0 on every cycle: fail (broke at t=2.010 s)",
        'step 1 wait_until "wait until EMFS_Fuel.FuelFlow > 300" fail: not true within 5 s',
    ]



class TtyText(io.StringIO):
    def isatty(self) -> bool:
        return True


def runs_in(clock: str, seconds: float) -> Behaviour:
    """A case that tells its sinks its clock, finishes a step and 12 s of 1 ms cycles, then takes
    ``seconds`` of wall time."""
    def run(plan: FakePlan, options: Mapping[str, Any]) -> FakeResult:
        for sink in options["sinks"]:
            sink.start(types.SimpleNamespace(clock=clock, period_ns=1_000_000))
            sink.test_record(0, "step", {"case": plan.id})
            sink.stats(0, {"cycles": 12_000})
        time.sleep(seconds)
        return FakeResult(record(plan.id, Verdict.PASS), None, {})
    return run


def test_progress_line_on_a_tty_in_wall_and_long_virtual_time(
        fake: Callable[..., FakeFile], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """Wall time: elapsed and steps. Virtual time: the schedule time reached too, from half a second
    of wall time on (a quick virtual case shows no line)."""
    two_cases(fake, runs_in("wall", 0.7), runs_in("virtual", 0.9))
    err = TtyText()
    monkeypatch.setattr(sys, "stderr", err)
    assert main(["test", "fuel.seq.yaml"]) == 0
    text = err.getvalue()
    assert re.search(r"\r\x1b\[Krig test: \[1/2\] fuel\[pla=30\]  0\.\d s, 1 step done", text), text
    assert re.search(r"\r\x1b\[Krig test: \[2/2\] fuel\[pla=60\]  sim 12\.0 s in 0\.[5-9] s, 1 step done", text), text
    assert "[2/2] fuel[pla=60]  sim 12.0 s in 0.4" not in text  # not before half a second
    assert text.endswith("\r\033[K")  # cleared before the case's own line
    capsys.readouterr()
    err.seek(0)
    err.truncate()
    two_cases(fake, runs_in("virtual", 0.3), runs_in("virtual", 0.3))
    assert main(["test", "fuel.seq.yaml"]) == 0
    assert "rig test:" not in err.getvalue()  # quick virtual cases: no line
    err.seek(0)
    err.truncate()
    assert main(["test", "fuel.seq.yaml", "-q"]) == 0
    assert err.getvalue() == ""


# ---------------------------------------------------------------------- real sequences (rig.sequence.file)
EMFS = ROOT / "configs" / "emfs_fuel.yaml"
FUEL = """\
name: {name}
rig: {rig}
tags: [fuel]
parameters: {{rms_high: {limits}}}
preconditions:
  - {{condition: "EMFS_Fuel.$valid == 1 and RIG_Operator.$valid == 1", timeout_s: 2}}
constraints:
  - {{name: no timeouts, condition: "stats.timeouts == 0"}}
steps:
  - set: {{target: RIG_Operator.PowerLeverAngle, value: 30}}
  - wait_until: {{condition: "abs(EMFS_Fuel.FuelFlow - 320) < 5", timeout_s: 5}}
  - wait: 3
  - measure: {{name: flow tracking error, kind: rms_error, over_s: 3, unit: PPH, high: "{{rms_high}}",
              actual: EMFS_Fuel.FuelFlow, reference: DECU_Status.FuelFlowDemand}}
"""


def fuel_sequences(d: Path) -> tuple[Path, Path]:
    """``fuel pass`` (RMS error <= 1 and <= 2 PPH: two cases) and ``fuel fail`` (<= 0.001 PPH)."""
    good, bad = d / "pass.seq.yaml", d / "fail.seq.yaml"
    good.write_text(FUEL.format(name="fuel pass", rig=EMFS, limits="[1, 2]"))
    bad.write_text(FUEL.format(name="fuel fail", rig=EMFS, limits="[0.001]"))
    return good, bad


def test_real_sequences_pass_and_fail_with_logs_junit_and_report(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fuel_sequences(tmp_path)
    logs, junit, report = tmp_path / "logs", tmp_path / "j.xml", tmp_path / "r.html"
    code = main(["test", str(tmp_path), "--log-dir", str(logs), "--junit", str(junit), "--report", str(report)])
    out = capsys.readouterr().out
    assert code == 1, out
    lines = out.splitlines()
    assert lines[0].startswith("FAIL") and "fuel fail[rms_high=0.001]" in lines[0]  # files in sorted order
    assert re.fullmatch(r" +flow tracking error = 0\.\d+ PPH, limits x <= 0\.001: fail", lines[1]), lines[1]
    assert [ln.split()[0] for ln in lines[2:4]] == ["PASS", "PASS"]
    assert "3 cases: 2 pass, 1 fail: FAIL" in out
    from rig.log.reader import iter_messages

    mcaps = sorted(p.name for p in logs.iterdir())
    assert mcaps == ["fuel_fail_rms_high=0.001.mcap", "fuel_pass_rms_high=1.mcap", "fuel_pass_rms_high=2.mcap"]
    verdicts = [m["verdict"] for _, _, m in iter_messages(logs / mcaps[0], ["/test/cases"])]
    assert verdicts == ["fail"]
    cases = {c.get("name"): c for c in ET.parse(junit).getroot().iter("testcase")}
    assert set(cases) == {"fuel fail[rms_high=0.001]", "fuel pass[rms_high=1]", "fuel pass[rms_high=2]"}
    assert cases["fuel fail[rms_high=0.001]"].find("failure") is not None
    html = report.read_text()
    assert "flow tracking error" in html and "data:image/png;base64," in html  # plots of the signals named

    # -k and --tag on the same files; virtual time: the same measured values again
    assert main(["test", str(tmp_path), "-k", "pass and not 2", "--tag", "fuel", "-q"]) == 0
    again = capsys.readouterr().out
    assert "fuel pass[rms_high=1]" in again and "rms_high=2" not in again and "1 case: 1 pass: PASS" in again


def test_python_m_rig_test_malformed_sequence_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.seq.yaml"
    bad.write_text(f"rig: {EMFS}\nsteps:\n  - wiat: 1\n")
    proc = subprocess.run([sys.executable, "-m", "rig", "test", str(bad)], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith(f"rig: error: {bad}:3:")
    assert "wiat" in proc.stderr and "Traceback" not in proc.stderr


def test_ctrl_c_aborts_the_running_case_exit_130_and_junit_says_aborted(tmp_path: Path) -> None:
    seq = tmp_path / "long.seq.yaml"
    seq.write_text(f"name: long wait\nrig: {EMFS}\nsteps:\n  - wait: 60\n"
                   "  - measure: {name: demand, kind: value_at, value: DECU_Status.FuelFlowDemand}\n")
    second = tmp_path / "next.seq.yaml"
    second.write_text(f"name: never run\nrig: {EMFS}\nsteps:\n  - wait: 1\n")
    junit, logs = tmp_path / "j.xml", tmp_path / "logs"
    proc = subprocess.Popen([sys.executable, "-m", "rig", "test", str(seq), str(second), "--clock", "wall",
                             "--junit", str(junit), "--log-dir", str(logs)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 60
        while not (logs / "long_wait.mcap").exists():
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        time.sleep(1.0)  # inside the wait step
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, (out, err)
    assert out.startswith("ABORTED") and "long wait" in out.splitlines()[0]
    assert "1 case not run" in out and "Traceback" not in err
    (case,) = ET.parse(junit).getroot().iter("testcase")
    error = case.find("error")
    assert case.get("name") == "long wait" and error is not None and error.get("type") == "aborted"
    assert 0.5 < float(case.get("time") or 0) < 30  # aborted during the 60 s wait
