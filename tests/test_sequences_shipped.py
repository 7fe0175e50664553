"""The shipped sequences (sequences/) pass through `rig test`; a wrong limit fails readably; the
same sequence runs HIL-style: only the plant role here, the DECU in another process."""

from __future__ import annotations

import json
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from rig.cli import main

ROOT = Path(__file__).resolve().parents[1]
SEQUENCES = ROOT / "sequences"


def test_every_shipped_sequence_passes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    junit = tmp_path / "junit.xml"
    assert main(["test", str(SEQUENCES), "--junit", str(junit), "-q"]) == 0, capsys.readouterr().out
    out = capsys.readouterr().out
    assert "22 cases: 22 pass" in out
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite is not None and suite.get("tests") == "22" and suite.get("failures") == "0"


def test_a_wrong_limit_fails_with_a_readable_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = (SEQUENCES / "emfs_fuel" / "pla_steps.seq.yaml").read_text()
    text = text.replace("rig: ../../configs/emfs_fuel.yaml", f"rig: {ROOT / 'configs' / 'emfs_fuel.yaml'}")
    text = text.replace("pla_deg: [30, 60, 90]", "pla_deg: [30]").replace("high: 1.0", "high: 0.001")
    seq = tmp_path / "wrong.seq.yaml"
    seq.write_text(text)
    report = tmp_path / "report.html"
    assert main(["test", str(seq), "--report", str(report)]) == 1
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("emfs_fuel pla steps[pla_deg=30]") and "fail" in x)
    assert "flow tracking error" in line and "x <= 0.001" in line
    html = report.read_text()
    assert "FAIL" in html and "flow tracking error" in html and "x &lt;= 0.001" in html


_HIL = """
set -e
sleep 2
exec "$PY" -m rig test "$SEQ" --role plant --bus "udp_multicast:239.74.163.2" --clock wall --junit "$JUNIT" -q
"""


# One rig is enough to show the HIL shape (each case is 17 s of wall time, the slowest of the suite,
# and CI has a 20-minute budget): the FHEV VCU, the controller with the most messages and the
# tightest deadlines (5 ms). The EMFS DECU as a process of its own is in tests/test_two_process.py,
# every shipped sequence in one process in test_every_shipped_sequence_passes above.
@pytest.mark.netns
@pytest.mark.parametrize(("sequence", "config", "ecu_role"), [
    ("fhev_engine_start/nominal.seq.yaml", "fhev_engine_start.yaml", "vcu"),
], ids=["fhev_engine_start"])
def test_the_sequence_runs_against_an_ecu_in_another_process(tmp_path: Path, sequence: str, config: str,
                                                             ecu_role: str) -> None:
    """HIL shape: the plant role runs the sequence, the ECU (DECU, VCU) runs as its own process
    (udp_multicast in a private network namespace, wall clock), with the verdicts of the
    one-process run."""
    pytest.importorskip("msgpack")
    from rig import netns

    # two wall-clock processes on a shared 2-core machine miss a 5 ms message's 3-cycle deadline now
    # and then (seen: 15 ms gaps of VCU_HSVCmd): the config and the sequence as copies with RX
    # timeouts of 10 cycles, everything else as shipped
    doc = yaml.safe_load((ROOT / "configs" / config).read_text())
    doc["dbc"] = [str((ROOT / "configs" / d).resolve()) for d in doc["dbc"]]
    doc["rx_timeout_factor"] = 10
    # the verdicts judge the control loop, which needs every cycle computed: on a loaded machine a
    # process that is descheduled catches up (overrun: catch_up) rather than drop the cycles
    doc["overrun"] = "catch_up"
    cfg = tmp_path / config
    cfg.write_text(yaml.safe_dump(doc))
    text = (SEQUENCES / sequence).read_text()
    seq = tmp_path / Path(sequence).name
    seq.write_text(text.replace(f"rig: ../../configs/{config}", f"rig: {cfg}"))
    env = {k: v for k, v in os.environ.items() if k != netns.ALLOW_ENV}
    env.update(PYTHONPATH=str(ROOT), PY=sys.executable, SEQ=str(seq), JUNIT=str(tmp_path / "hil.xml"))
    ecu = [sys.executable, "-m", "rig", "run", str(cfg), "--role", ecu_role,
           "--clock", "wall", "--bus", "udp_multicast:239.74.163.2", "--duration", "16", "--no-log", "-q"]
    plant, other = netns.run_in_netns([["sh", "-c", _HIL], ecu], timeout=120, cwd=ROOT, env=env)
    assert plant.returncode == 0, plant.stdout + plant.stderr
    assert other.returncode == 0, other.stderr
    case = ET.parse(tmp_path / "hil.xml").getroot().find("testsuite/testcase")
    assert case is not None and case.find("failure") is None and case.find("error") is None
    props = {p.get("name"): p.get("value") for p in case.iter("property")}
    assert json.dumps(props) and len(props) >= 3  # the measurements are there
