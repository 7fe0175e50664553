"""The Python API of test sequences (rig/sequence/case.py) on the EMFS fuel loop, in virtual time."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from rig.clock import VirtualClock
from rig.config import parse_config
from rig.log.reader import iter_messages
from rig.loop import Rig
from rig.sequence.case import Case
from rig.sequence.errors import SequenceError
from rig.sequence.records import CaseRecord
from rig.sequence.verdict import Verdict
from rig.sinks import MemorySink

ROOT = Path(__file__).resolve().parents[1]
EMFS = ROOT / "configs" / "emfs_fuel.yaml"


def emfs(channel: str) -> Any:
    doc: dict[str, Any] = yaml.safe_load(EMFS.read_text())
    doc["bus"] = f"local:{channel}"
    doc["duration_s"] = None
    return parse_config(doc, EMFS, yaml.safe_dump(doc))


def fuel_tracking(rig: Rig, *, rms_limit: float = 1.0) -> CaseRecord:
    """PLA 10 -> 30 deg: the flow follows the DECU's demand (320 PPH at 30 deg)."""
    with Case(rig, "fuel tracking", params={"pla_deg": 30}) as case:
        case.precondition("EMFS_Fuel.$valid == 1 and RIG_Operator.$valid == 1", timeout_s=2.0)
        case.constrain("no E2E errors", "stats.e2e_errors == 0")
        case.constrain("no timeouts", "stats.timeouts == 0")
        case.set("RIG_Operator.PowerLeverAngle", 30.0)
        took = case.wait_until("abs(EMFS_Fuel.FuelFlow - 320) < 5", timeout_s=5.0)
        assert 0.1 < took < 5.0
        case.wait(3.0)  # settle
        case.measure("flow at demand", "rms_error", over_s=3.0, unit="PPH", high=rms_limit,
                     actual="EMFS_Fuel.FuelFlow", reference="DECU_Status.FuelFlowDemand")
        case.measure("demand", "value_at", unit="PPH", equals=320.0, tolerance=0.5, value="DECU_Status.FuelFlowDemand")
        case.hold("DECU_Status.DECU_FaultCode == 0", 0.5)
    assert case.record is not None
    return case.record


def test_a_passing_case_records_every_step_and_measurement(tmp_path: Path) -> None:
    sink = MemorySink()
    log = tmp_path / "case.mcap"
    with Rig(emfs("case_pass"), clock=VirtualClock(), log_path=log, sinks=[sink]) as rig:
        rig.run(until_ns=1_000_000_000)
        record = fuel_tracking(rig)
    assert record.verdict is Verdict.PASS, [(s.name, s.verdict, s.message) for s in record.steps]
    kinds = [s.kind for s in record.steps]
    assert kinds == ["precondition", "set", "wait_until", "wait", "measure", "measure", "hold"]
    by_name = {m.name: m for m in record.measurements}
    assert by_name["flow at demand"].value < 1.0 and by_name["flow at demand"].unit == "PPH"
    assert by_name["demand"].value == pytest.approx(320.0)
    assert by_name["no E2E errors"].verdict is Verdict.PASS and by_name["no timeouts"].verdict is Verdict.PASS
    # the records went to every sink: memory and the MCAP channels
    kinds_seen = [r.name for r in sink.test_records]
    assert kinds_seen.count("step") == 7 and kinds_seen[-1] == "case"
    topics = {t for t, _, _ in iter_messages(log, ["/test/steps", "/test/measurements", "/test/cases"])}
    assert topics == {"/test/steps", "/test/measurements", "/test/cases"}
    cases = [m for _, _, m in iter_messages(log, ["/test/cases"])]
    assert cases[0]["verdict"] == "pass" and cases[0]["case"] == "fuel tracking"


def test_a_wrong_limit_fails_the_case_and_two_runs_are_identical() -> None:
    records = []
    for channel in ("case_fail_a", "case_fail_b"):
        with Rig(emfs(channel), clock=VirtualClock(), log_path=False) as rig:
            rig.run(until_ns=1_000_000_000)
            records.append(fuel_tracking(rig, rms_limit=0.001))
    a, b = records
    assert a.verdict is Verdict.FAIL
    failed = [m for m in a.measurements if m.verdict is Verdict.FAIL]
    assert [m.name for m in failed] == ["flow at demand"] and failed[0].limits == "x <= 0.001"
    assert a == b  # virtual time: the same verdicts and measured values


def test_fault_steps_and_suspended_constraints() -> None:
    with Rig(emfs("case_fault"), clock=VirtualClock(), log_path=False) as rig:
        rig.run(until_ns=2_000_000_000)
        with Case(rig, "feedback loss") as case:
            case.constrain("no timeouts", "stats.timeouts == 0")
            with case.suspended("no timeouts"):
                case.fault("drop", message="EMFS_Fuel", duration_s=1.0)
                t = case.wait_until("DECU_Status.DECU_FaultCode == 5", timeout_s=0.5)
                # RX timeout 30 ms + a DECU step (10 ms) + DECU_Status's 100 ms cycle + 1 ms on the bus
                case.measure("detection time", "value_at", unit="s", high=0.141, value=str(t))
                case.wait(1.0)
            case.wait_until("DECU_Status.DECU_FaultCode == 0", timeout_s=1.0)
        record = case.record
    assert record is not None and record.verdict is Verdict.PASS, [(s.name, s.verdict, s.message) for s in record.steps]


def test_a_broken_constraint_fails_the_case() -> None:
    with Rig(emfs("case_constraint"), clock=VirtualClock(), log_path=False) as rig:
        rig.run(until_ns=2_000_000_000)
        with Case(rig, "unsuspended fault") as case:
            case.constrain("no timeouts", "stats.timeouts == 0")
            case.fault("drop", message="EMFS_Fuel", duration_s=0.5)
            case.wait(1.0)
        record = case.record
    assert record is not None and record.verdict is Verdict.FAIL
    broken = next(m for m in record.measurements if m.name == "no timeouts")
    assert broken.verdict is Verdict.FAIL and broken.message.startswith("broke at t=2.0")


def test_precondition_not_met_is_inconclusive_and_teardown_runs_once() -> None:
    calls: list[str] = []
    with Rig(emfs("case_pre"), roles=["ecu"], clock=VirtualClock(), log_path=False) as rig:
        with Case(rig, "no plant") as case:
            case.teardown(lambda: calls.append("teardown"))
            case.precondition("EMFS_Fuel.$valid == 1", timeout_s=0.2)
            case.wait(1.0)  # not reached
        record = case.record
        case.close()
    assert record is not None and record.verdict is Verdict.INCONCLUSIVE and "precondition" in record.error
    assert calls == ["teardown"]
    assert [s.kind for s in record.steps] == ["precondition"]


def test_node_input_ramp_and_choice_names() -> None:
    with Rig(emfs("case_ramp"), clock=VirtualClock(), log_path=False) as rig:
        rig.run(until_ns=1_000_000_000)
        with Case(rig, "ramp") as case:
            case.ramp("decu.pla_deg", 30.0, over_s=1.0)
            case.wait(0.01)  # the DECU (10 ms) reads its inputs at its next step
            case.measure("pla seen", "value_at", equals=30.0, value="decu.pla_deg")
            case.wait_until("DECU_Status.FuelFlowDemand > 300", timeout_s=3.0)
        assert case.record is not None and case.record.verdict is Verdict.PASS
        rig.run(duration_ns=100_000_000)
        assert rig.nodes["decu"].inputs["pla_deg"] == pytest.approx(10.0)  # the profile again


@pytest.mark.parametrize(("condition", "text"), [
    ("EMFS_Fuel.Nope > 1", 'unknown signal "Nope"'),
    ("__import__('os')", "<python>"),
    ("EMFS_Fuel.FuelFlow >", "<python>"),
])
def test_bad_conditions_are_one_line_errors(condition: str, text: str) -> None:
    with Rig(emfs("case_bad"), clock=VirtualClock(), log_path=False) as rig, Case(rig, "bad") as case:
        with pytest.raises(SequenceError) as err:
            case.wait_until(condition, timeout_s=0.1)
        assert text in str(err.value) and "\n" not in str(err.value)
