"""JUnit XML from case records (rig.sequence.junit), read back with xml.etree as Jenkins/GitLab would."""

from __future__ import annotations

import datetime as dt
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from rig.errors import RigError
from rig.sequence.junit import OUTCOME, write_junit
from rig.sequence.records import NO_STEP, CaseRecord, MeasurementRecord, StepRecord
from rig.sequence.report import ReportError
from rig.sequence.verdict import Verdict

MS = 1_000_000
S = 1_000_000_000
SUREFIRE_TIME = re.compile(r"(([0-9]{0,3},)*[0-9]{3}|[0-9]{0,3})*(\.[0-9]{0,3})?")


def _m(
    name: str, value: float, limits: str, verdict: Verdict, step: int, unit: str = "s"
) -> MeasurementRecord:
    return MeasurementRecord(name, value, unit, limits, verdict, 1 * S, 2 * S, step)


def _case(
    case_id: str,
    verdict: Verdict,
    *,
    error: str = "",
    measurements: tuple[MeasurementRecord, ...] = (),
    steps: tuple[StepRecord, ...] = (),
    t_end_ns: int = 2 * S,
) -> CaseRecord:
    return CaseRecord(
        case_id,
        "fhev_engine_start",
        {"torque_nm": case_id[-3:-1]},
        ("fhev",),
        verdict,
        0,
        t_end_ns,
        steps,
        measurements,
        error,
    )


PASSING = _case(
    "fhev_engine_start[40]",
    Verdict.PASS,
    measurements=(
        _m("transition_time", 1.26, "1.071 <= x <= 1.449", Verdict.PASS, 1),
        _m("e2e_errors", 0.0, "== 0", Verdict.PASS, NO_STEP, unit=""),
    ),
    steps=(
        StepRecord("fhev_engine_start[40]", 0, "request", "set", Verdict.PASS, 0, 0),
        StepRecord("fhev_engine_start[40]", 1, "start", "measure", Verdict.PASS, 1 * S, 2 * S),
    ),
    t_end_ns=2_345_678_901,
)
FAILING = _case(
    "fhev_engine_start[80]",
    Verdict.FAIL,
    measurements=(
        _m("transition_time", 1.62, "1.071 <= x <= 1.449", Verdict.FAIL, 1),
        _m("peak_jerk", 9.1, "<= 8.25", Verdict.FAIL, 1, unit="m/s³"),
    ),
    steps=(
        StepRecord("fhev_engine_start[80]", 0, "request", "set", Verdict.PASS, 0, 0),
        StepRecord("fhev_engine_start[80]", 1, "start", "measure", Verdict.FAIL, 1 * S, 2 * S),
    ),
)
ERRORED = _case(
    "fhev_engine_start[60]", Verdict.ERROR, error="RunError: node vcu raised ZeroDivisionError"
)
ABORTED = _case("fhev_engine_start[70]", Verdict.ABORTED, error="aborted by SIGINT in step 2")
SKIPPED = _case("fhev_engine_start[90]", Verdict.SKIPPED, t_end_ns=0)
INCONCLUSIVE = _case("fhev_engine_start[99]", Verdict.INCONCLUSIVE)
ALL = (PASSING, FAILING, ERRORED, ABORTED, SKIPPED, INCONCLUSIVE)


@pytest.fixture
def doc(tmp_path: Path) -> ET.Element:
    path = write_junit(ALL, tmp_path / "junit.xml", suite="sequences")
    assert path == tmp_path / "junit.xml"
    assert path.read_bytes().startswith(b"<?xml version='1.0' encoding='utf-8'?>")
    return ET.parse(path).getroot()


def _cases(root: ET.Element) -> dict[str, ET.Element]:
    return {tc.attrib["name"]: tc for tc in root.iter("testcase")}


def _one(root: ET.Element, path: str) -> ET.Element:
    found = root.find(path)
    assert found is not None, path
    return found


def _props(tc: ET.Element) -> dict[str, str]:
    return {p.attrib["name"]: p.attrib["value"] for p in tc.iterfind("properties/property")}


def test_suite_structure_and_counts(doc: ET.Element) -> None:
    assert doc.tag == "testsuites"
    suites = doc.findall("testsuite")
    assert len(suites) == 1
    suite = suites[0]
    expected = {"name": "sequences", "tests": "6", "failures": "2", "errors": "2", "skipped": "1"}
    for key, value in expected.items():
        assert suite.attrib[key] == value, key
        assert doc.attrib[key] == value, key
    assert suite.attrib["time"] == "10.346"  # 2.346 + 4 x 2.000 + 0
    assert "timestamp" not in suite.attrib  # records hold schedule time only
    assert [tc.attrib["name"] for tc in suite.findall("testcase")] == [c.id for c in ALL]
    assert {tc.attrib["classname"] for tc in suite.findall("testcase")} == {"sequences"}
    for tc in suite.findall("testcase"):
        assert SUREFIRE_TIME.fullmatch(tc.attrib["time"])
    assert SUREFIRE_TIME.fullmatch(suite.attrib["time"])
    assert _cases(doc)["fhev_engine_start[40]"].attrib["time"] == "2.346"


def test_outcome_element_per_verdict(doc: ET.Element) -> None:
    outcomes = {}
    for name, tc in _cases(doc).items():
        children = [c for c in tc if c.tag in ("failure", "error", "skipped")]
        assert len(children) <= 1, name
        outcomes[name] = (
            (children[0].tag, children[0].attrib["type"]) if children else ("passed", "")
        )
    assert outcomes == {
        "fhev_engine_start[40]": ("passed", ""),
        "fhev_engine_start[80]": ("failure", "fail"),
        "fhev_engine_start[60]": ("error", "error"),
        "fhev_engine_start[70]": ("error", "aborted"),
        "fhev_engine_start[90]": ("skipped", "skipped"),
        "fhev_engine_start[99]": ("failure", "inconclusive"),
    }
    assert set(OUTCOME) == set(Verdict)


def test_child_order_properties_outcome_system_out(doc: ET.Element) -> None:
    order = ["properties", "failure", "error", "skipped", "system-out"]
    for tc in doc.iter("testcase"):
        tags = [c.tag for c in tc]
        assert tags == sorted(tags, key=order.index), tags
        assert tags[0] == "properties"


def test_measurements_as_properties(doc: ET.Element) -> None:
    props = _props(_cases(doc)["fhev_engine_start[40]"])
    assert props == {
        "case.verdict": "pass",
        "case.param.torque_nm": "40",
        "case.tags": "fhev",
        "transition_time": "1.26 s [1.071 <= x <= 1.449] pass",
        "e2e_errors": "0 [== 0] pass",
    }
    failing = _props(_cases(doc)["fhev_engine_start[80]"])
    assert failing["peak_jerk"] == "9.1 m/s³ [<= 8.25] fail"
    assert failing["case.verdict"] == "fail"


def test_failure_names_measured_value_and_limit(doc: ET.Element) -> None:
    failure = _cases(doc)["fhev_engine_start[80]"].find("failure")
    assert failure is not None
    assert failure.attrib["message"] == (
        'transition_time = 1.62 s, limits 1.071 <= x <= 1.449, fail (step 1 "start") (+1 more)'
    )
    assert failure.text is not None
    lines = failure.text.splitlines()
    assert lines == [
        'transition_time = 1.62 s, limits 1.071 <= x <= 1.449, fail (step 1 "start")',
        'peak_jerk = 9.1 m/s³, limits <= 8.25, fail (step 1 "start")',
    ]


def test_error_and_aborted_carry_the_case_error(doc: ET.Element) -> None:
    error = _cases(doc)["fhev_engine_start[60]"].find("error")
    assert (
        error is not None
        and error.attrib["message"] == "RunError: node vcu raised ZeroDivisionError"
    )
    aborted = _cases(doc)["fhev_engine_start[70]"].find("error")
    assert aborted is not None and aborted.attrib["message"] == "aborted by SIGINT in step 2"


def test_inconclusive_says_why(doc: ET.Element) -> None:
    failure = _cases(doc)["fhev_engine_start[99]"].find("failure")
    assert failure is not None and failure.attrib["message"] == "inconclusive: nothing was measured"


def test_system_out_lists_steps_and_measurements(doc: ET.Element) -> None:
    out = _cases(doc)["fhev_engine_start[80]"].findtext("system-out")
    assert out is not None
    assert out.splitlines() == [
        'step 0 set "request" pass [0.000 .. 0.000 s]',
        'step 1 measure "start" fail [1.000 .. 2.000 s]',
        'transition_time = 1.62 s, limits 1.071 <= x <= 1.449, fail (step 1 "start")',
        'peak_jerk = 9.1 m/s³, limits <= 8.25, fail (step 1 "start")',
    ]
    assert _cases(doc)["fhev_engine_start[90]"].find("system-out") is None  # nothing ran


def test_failed_step_without_measurement_is_the_failure(tmp_path: Path) -> None:
    step = StepRecord(
        "c",
        3,
        "wait for Run",
        "wait_until",
        Verdict.FAIL,
        0,
        3 * S,
        message='condition not met within 3 s: VCU_Status.VCU_DriveMode == "Run"',
    )
    case = CaseRecord("c", "c", {}, (), Verdict.FAIL, 0, 3 * S, (step,), ())
    root = ET.parse(write_junit([case], tmp_path / "j.xml", suite="s")).getroot()
    failure = root.find("testsuite/testcase/failure")
    assert failure is not None
    assert failure.attrib["message"] == (
        'step 3 wait_until "wait for Run" fail [0.000 .. 3.000 s]: '
        'condition not met within 3 s: VCU_Status.VCU_DriveMode == "Run"'
    )


def test_retried_measurements_keep_every_attempt(tmp_path: Path) -> None:
    first = _m("settle", 1.4, "<= 1", Verdict.FAIL, 2)
    second = _m("settle", 0.8, "<= 1", Verdict.PASS, 2)
    steps = (
        StepRecord("r", 2, "step IGV", "measure", Verdict.FAIL, 0, S, 1, measurements=(first,)),
        StepRecord(
            "r", 2, "step IGV", "measure", Verdict.PASS, S, 2 * S, 2, measurements=(second,)
        ),
    )
    case = CaseRecord("r", "r", {}, (), Verdict.PASS, 0, 2 * S, steps, (first, second))
    tc = (
        ET.parse(write_junit([case], tmp_path / "j.xml", suite="s"))
        .getroot()
        .find("testsuite/testcase")
    )
    assert tc is not None
    props = _props(tc)
    assert props["settle"] == "1.4 s [<= 1] fail" and props["settle #2"] == "0.8 s [<= 1] pass"
    out = tc.findtext("system-out") or ""
    assert 'step 2 measure "step IGV" attempt 2 pass' in out


def test_nan_value_and_no_limits(tmp_path: Path) -> None:
    nan = MeasurementRecord(
        "rise", float("nan"), "s", "<= 0.5", Verdict.FAIL, 0, S, NO_STEP, "never reached 90 %"
    )
    rec = MeasurementRecord("speed", 812.5, "rpm", "", Verdict.PASS, S, S)
    case = CaseRecord("n", "n", {}, (), Verdict.FAIL, 0, S, (), (nan, rec))
    tc = (
        ET.parse(write_junit([case], tmp_path / "j.xml", suite="s"))
        .getroot()
        .find("testsuite/testcase")
    )
    assert tc is not None
    assert _props(tc)["rise"] == "nan s [<= 0.5] fail"
    assert _props(tc)["speed"] == "812.5 rpm pass"
    failure = tc.find("failure")
    assert failure is not None
    assert failure.attrib["message"] == "rise = nan s, limits <= 0.5, fail: never reached 90 %"


def test_odd_characters_survive_as_valid_xml(tmp_path: Path) -> None:
    odd = "a<b>&\"c'\x00\x1b\ud800\ufffe é€\n]]>"
    m = MeasurementRecord(odd, 1.0, odd, odd, Verdict.FAIL, 0, S, NO_STEP, odd)
    case = CaseRecord(
        odd,
        odd,
        {odd: odd},
        (odd,),
        Verdict.ERROR,
        0,
        S,
        (StepRecord(odd, 0, odd, odd, Verdict.ERROR, 0, S, message=odd),),
        (m,),
        error=odd,
    )
    path = write_junit([case], tmp_path / "odd.xml", suite=odd)
    path.read_bytes().decode("utf-8")  # valid UTF-8 despite the lone surrogate
    root = ET.parse(path).getroot()  # well-formed despite the control characters
    shown = "a<b>&\"c'\\x00\\x1b\\ud800\\ufffe é€\n]]>"
    tc = root.find("testsuite/testcase")
    assert tc is not None
    assert tc.attrib["name"] == shown and tc.attrib["classname"] == shown
    assert _one(root, "testsuite").attrib["name"] == shown
    error = tc.find("error")
    assert error is not None and error.attrib["message"] == shown  # newline in an attribute kept
    assert _props(tc)[f"case.param.{shown}"] == shown
    assert shown in (tc.findtext("system-out") or "")


def test_timestamp_attribute(tmp_path: Path) -> None:
    when = dt.datetime(2026, 3, 4, 5, 6, 7, 890, tzinfo=dt.UTC)
    root = ET.parse(write_junit([PASSING], tmp_path / "j.xml", suite="s", timestamp=when)).getroot()
    assert _one(root, "testsuite").attrib["timestamp"] == "2026-03-04T05:06:07"


def test_empty_run_is_a_valid_empty_suite(tmp_path: Path) -> None:
    root = ET.parse(write_junit([], tmp_path / "j.xml", suite="s")).getroot()
    suite = root.find("testsuite")
    assert suite is not None and suite.attrib["tests"] == "0" and suite.attrib["time"] == "0.000"
    assert not list(suite)


def test_unwritable_path_is_one_line_report_error(tmp_path: Path) -> None:
    with pytest.raises(ReportError) as info:
        write_junit(ALL, tmp_path / "no" / "junit.xml", suite="s")
    assert isinstance(info.value, RigError)
    message = str(info.value)
    assert (
        "\n" not in message
        and message.startswith('cannot write JUnit XML "')
        and "no/junit.xml" in message
    )


def test_rewrite_replaces_whole_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    path = tmp_path / "junit.xml"
    path.write_text("old content that is longer than nothing " * 100)
    write_junit([PASSING], path, suite="s")
    assert _one(ET.parse(path).getroot(), "testsuite").attrib["tests"] == "1"
    assert [p.name for p in tmp_path.iterdir()] == ["junit.xml"]
