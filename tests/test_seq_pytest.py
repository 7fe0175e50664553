"""The pytest plugin (rig/sequence/pytest_plugin.py): ``*.seq.yaml`` as pytest items, the ``rig`` fixture.

Run through pytest's own ``pytester`` on a tmp dir, so the plugin is loaded as any project loads it:
from its ``pytest11`` entry point. The first tests use a fake ``rig.sequence.file`` (every verdict
reachable); the last ones run real sequences over configs/emfs_fuel.yaml.
"""

from __future__ import annotations

import sys
import types
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

from rig.sequence.errors import SequenceError, SourcePos
from rig.sequence.records import CaseRecord, MeasurementRecord, StepRecord
from rig.sequence.verdict import Verdict

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]
EMFS = ROOT / "configs" / "emfs_fuel.yaml"
S = 1_000_000_000


@pytest.fixture(scope="module", autouse=True)
def _models_imported() -> None:
    """Import what a run of the EMFS rig imports (numpy, numba, the models) before any in-process
    pytester run: pytester drops the modules first imported inside a run, and numpy cannot be
    imported twice in one process."""
    from rig.config import load_config
    from rig.loop import Rig

    with Rig(load_config(EMFS), bus="local:test-seq-pytest-imports", log_path=False):
        pass


# ---------------------------------------------------------------------- a fake rig.sequence.file
@dataclass(frozen=True)
class FakeSequence:
    path: Path
    cases: Mapping[str, str]
    tags: tuple[str, ...]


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
    series: Mapping[str, Any]


class FakeFile:
    """Files hold ``cases: {id: verdict}`` (and ``tags:``); ``broken: true`` is malformed."""

    def __init__(self) -> None:
        self.channels: list[str] = []

    def module(self) -> types.ModuleType:
        mod = types.ModuleType("rig.sequence.file")
        mod.load_sequence = self.load_sequence  # type: ignore[attr-defined]
        mod.expand = self.expand  # type: ignore[attr-defined]
        mod.run_case = self.run_case  # type: ignore[attr-defined]
        return mod

    def load_sequence(self, path: Path) -> FakeSequence:
        doc = yaml.safe_load(Path(path).read_text())
        if doc.get("broken"):
            raise SequenceError(SourcePos(str(path), 2, 3), 'unknown step "wiat" (steps: set, wait)')
        return FakeSequence(Path(path), doc["cases"], tuple(doc.get("tags", ())))

    def expand(self, seq: FakeSequence) -> list[FakePlan]:
        return [FakePlan(i, i, {}, seq.tags, seq) for i in seq.cases]

    def run_case(self, plan: FakePlan, *, channel: str | None = None, log_path: Any = False) -> FakeResult:
        assert channel is not None
        self.channels.append(channel)
        verdict = Verdict(plan.sequence.cases[plan.id])
        m = MeasurementRecord("tracking error", 0.42 if verdict is Verdict.FAIL else 0.05, "PPH", "x <= 0.1",
                              Verdict.FAIL if verdict is Verdict.FAIL else Verdict.PASS, S, 2 * S, 0)
        step = StepRecord(plan.id, 0, "measure tracking error", "measure", m.verdict, S, 2 * S, 1, "", (m,))
        error = {Verdict.ERROR: "BusError: socketcan:vcan9: no such device", Verdict.SKIPPED: "not on this rig",
                 Verdict.ABORTED: "aborted (SIGINT)"}.get(verdict, "")
        rec = CaseRecord(plan.id, plan.name, {}, plan.tags, verdict, 0, 2 * S, (step,), (m,), error)
        return FakeResult(rec, None, {})


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> FakeFile:
    f = FakeFile()
    monkeypatch.setitem(sys.modules, "rig.sequence.file", f.module())
    return f


def test_cases_are_items_with_pytest_outcomes_and_readable_failures(
        pytester: pytest.Pytester, fake: FakeFile) -> None:
    pytester.makefile(".seq.yaml", good="cases: {fuel_a: pass, fuel_b: pass}",
                      bad="cases: {bad_limit: fail, bus_gone: error, other_rig: skipped}")
    pytester.makefile(".yaml", plain="cases: {not_a_sequence: fail}")  # not *.seq.yaml: not collected
    result = pytester.runpytest("-rA")
    result.assert_outcomes(passed=2, failed=2, skipped=1)
    assert len(set(fake.channels)) == 5  # one bus per item
    out = result.stdout.str()
    result.stdout.fnmatch_lines([
        "*bad_limit: fail",
        "*  tracking error = 0.42 PPH, limits x <= 0.1: fail",
    ])
    result.stdout.fnmatch_lines(["*bus_gone: error", "*  BusError: socketcan:vcan9: no such device"])
    result.stdout.fnmatch_lines(["SKIPPED*not on this rig"])
    assert "Traceback" not in out and "def runtest" not in out
    result.stdout.fnmatch_lines(["PASSED good.seq.yaml::fuel_a", "FAILED bad.seq.yaml::bad_limit*"])


def test_k_selects_by_case_id_and_tag(pytester: pytest.Pytester, fake: FakeFile) -> None:
    pytester.makefile(".seq.yaml", one="cases: {'fuel[pla=30]': pass, 'fuel[pla=60]': fail}",
                      two="{cases: {'igv step': pass}, tags: [emfs_full]}")
    result = pytester.runpytest("-k", "pla and not 60")
    result.assert_outcomes(passed=1, deselected=2)
    result = pytester.runpytest("-k", "emfs_full", "-v")
    result.assert_outcomes(passed=1, deselected=2)
    result.stdout.fnmatch_lines(["two.seq.yaml::igv step PASSED*"])


def test_junitxml_has_a_testcase_per_case_with_measurements_as_properties(
        pytester: pytest.Pytester, fake: FakeFile) -> None:
    pytester.makefile(".seq.yaml", fuel="cases: {'fuel[pla=30]': pass, 'fuel[pla=60]': fail}")
    pytester.runpytest("--junitxml=out.xml").assert_outcomes(passed=1, failed=1)
    root = ET.parse(pytester.path / "out.xml").getroot()
    cases = {c.get("name"): c for c in root.iter("testcase")}
    assert set(cases) == {"fuel[pla=30]", "fuel[pla=60]"}
    props = {p.get("name"): p.get("value") for p in cases["fuel[pla=60]"].iter("property")}
    assert props == {"verdict": "fail", "tracking error": "0.42 PPH [x <= 0.1] fail"}
    failure = cases["fuel[pla=60]"].find("failure")
    assert failure is not None and "tracking error = 0.42 PPH, limits x <= 0.1: fail" in (failure.text or "")
    assert cases["fuel[pla=30]"].find("failure") is None


def test_a_malformed_sequence_is_a_one_line_collection_error(pytester: pytest.Pytester, fake: FakeFile) -> None:
    pytester.makefile(".seq.yaml", broken="broken: true", fine="cases: {fine: pass}")
    result = pytester.runpytest()
    result.assert_outcomes(errors=1)  # pytest runs nothing when collection fails
    result.stdout.fnmatch_lines(["*broken.seq.yaml:2:3: unknown step \"wiat\" (steps: set, wait)"])
    assert "Traceback" not in result.stdout.str()


def test_an_aborted_case_stops_the_session(pytester: pytest.Pytester, fake: FakeFile) -> None:
    pytester.makefile(".seq.yaml", a="cases: {first: aborted, second: pass}")
    result = pytester.runpytest(no_reraise_ctrlc=True)
    assert result.ret == pytest.ExitCode.INTERRUPTED
    assert fake.channels and len(fake.channels) == 1


def test_a_directory_without_sequences_collects_as_before(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_plain="def test_one():\n    assert True\n")
    pytester.makefile(".yaml", config="name: x")
    result = pytester.runpytest("-p", "rig_sequences")  # already loaded from the entry point: no error
    result.assert_outcomes(passed=1)


# ---------------------------------------------------------------------- the rig fixture (real)
def test_rig_fixture_builds_rigs_on_their_own_bus_and_closes_them(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_user=f"""
        from rig.sequence.case import Case
        from rig.sequence.verdict import Verdict

        KEEP = []

        def test_drive(rig):
            r = rig({str(EMFS)!r}, clock="virtual")
            other = rig({str(EMFS)!r}, clock="virtual")
            buses = {{str(ro.bus) for ro in r.plan.roles}}
            assert all(b.startswith("local:pytest-rig-") for b in buses)
            assert not buses & {{str(ro.bus) for ro in other.plan.roles}}
            with Case(r, "pla 30") as case:
                case.precondition("EMFS_Fuel.$valid == 1", timeout_s=2.0)
                case.set("RIG_Operator.PowerLeverAngle", 30.0)
                case.wait_until("abs(EMFS_Fuel.FuelFlow - 320) < 5", timeout_s=5.0)
            assert case.record.verdict is Verdict.PASS
            KEEP.extend([r, other])

        def test_closed():
            assert KEEP and all(r._closed for r in KEEP)
    """)
    pytester.runpytest("-p", "no:cacheprovider").assert_outcomes(passed=2)


# ---------------------------------------------------------------------- real sequences (rig.sequence.file)
FUEL = """\
name: {name}
rig: {rig}
tags: [fuel]
parameters: {{rms_high: {limits}}}
preconditions:
  - {{condition: "EMFS_Fuel.$valid == 1 and RIG_Operator.$valid == 1", timeout_s: 2}}
steps:
  - set: {{target: RIG_Operator.PowerLeverAngle, value: 30}}
  - wait_until: {{condition: "abs(EMFS_Fuel.FuelFlow - 320) < 5", timeout_s: 5}}
  - wait: 3
  - measure: {{name: flow tracking error, kind: rms_error, over_s: 3, unit: PPH, high: "{{rms_high}}",
              actual: EMFS_Fuel.FuelFlow, reference: DECU_Status.FuelFlowDemand}}
"""


def test_real_sequences_pass_fail_k_and_junitxml(pytester: pytest.Pytester) -> None:
    pytester.makefile(".seq.yaml", good=FUEL.format(name="fuel", rig=EMFS, limits="[1, 2]"),
                      bad=FUEL.format(name="tight", rig=EMFS, limits="[0.001]"))
    result = pytester.runpytest("-v", "--junitxml=out.xml", "--rig-log-dir=logs")
    result.assert_outcomes(passed=2, failed=1)
    result.stdout.fnmatch_lines([
        "bad.seq.yaml::tight[[]rms_high=0.001[]] FAILED*",
        "good.seq.yaml::fuel[[]rms_high=1[]] PASSED*",
        "good.seq.yaml::fuel[[]rms_high=2[]] PASSED*",
    ])
    result.stdout.re_match_lines([r"tight\[rms_high=0\.001\]: fail",
                                  r"  flow tracking error = 0\.\d+ PPH, limits x <= 0\.001: fail"])
    assert "Traceback" not in result.stdout.str()
    cases = {c.get("name"): c for c in ET.parse(pytester.path / "out.xml").getroot().iter("testcase")}
    assert set(cases) == {"tight[rms_high=0.001]", "fuel[rms_high=1]", "fuel[rms_high=2]"}
    props = {p.get("name"): p.get("value") or "" for p in cases["fuel[rms_high=2]"].iter("property")}
    assert props["verdict"] == "pass" and props["flow tracking error"].endswith(" PPH [x <= 2] pass")
    assert sorted(p.name for p in (pytester.path / "logs").iterdir()) == [
        "fuel_rms_high=1.mcap", "fuel_rms_high=2.mcap", "tight_rms_high=0.001.mcap"]

    result = pytester.runpytest("-k", "fuel and not 2 and not tight")
    result.assert_outcomes(passed=1, deselected=2)


def test_real_malformed_sequence_is_a_collection_error_naming_file_and_line(pytester: pytest.Pytester) -> None:
    path = pytester.makefile(".seq.yaml", broken=f"rig: {EMFS}\nsteps:\n  - wiat: 1\n")
    result = pytester.runpytest()
    result.assert_outcomes(errors=1)
    result.stdout.re_match_lines([rf"{path}:3:\d+: .*wiat.*"])
    assert "Traceback" not in result.stdout.str()
