"""JUnit XML from case records, in the form Jenkins and GitLab read.

One ``<testsuites>`` root holding one ``<testsuite name=SUITE>``; one ``<testcase>`` per case id
(``classname`` = the suite, ``name`` = the case id), in the order given::

    <testcase classname="emfs_full" name="emfs_full[step=20]" time="3.000">
      <properties>
        <property name="case.verdict" value="fail"/>
        <property name="case.param.step" value="20"/>
        <property name="case.tags" value="emfs, smoke"/>
        <property name="overshoot_igv" value="7.1 % [<= 5] fail"/>        (one per measurement)
      </properties>
      <failure type="fail" message='overshoot_igv = 7.1 % outside limits &lt;= 5 (step 4 "IGV step")'>
        ...every failed measurement and step, one a line...</failure>
      <system-out>...every step and measurement, one a line...</system-out>
    </testcase>

Verdicts map to JUnit outcomes (:data:`OUTCOME`): ``PASS`` -> no child (passed); ``FAIL`` and
``INCONCLUSIVE`` -> ``<failure>`` (a case that proved nothing must not turn a pipeline green);
``ERROR`` and ``ABORTED`` -> ``<error>`` with the case's one-line error; ``SKIPPED`` ->
``<skipped>``. The element's ``type`` is the verdict's lower-case name, and the property
``case.verdict`` keeps it for tools that want the six verdicts back. A measurement's property
value is ``VALUE UNIT [LIMITS] VERDICT`` (``nan`` when it could not be measured); a name taken
twice in a case (a retried step) gets `` #2``, `` #3`` ...

Times are seconds with three decimals (the surefire pattern Jenkins validates against), the
``failures``/``errors``/``skipped`` counts follow the outcomes above. Characters that XML 1.0
cannot hold at all (control characters other than tab, newline, carriage return; lone
surrogates; U+FFFE/U+FFFF) are written as ``\\xNN`` / ``\\uNNNN`` text; everything else is
escaped by the XML writer. The file is written whole or not at all (a temporary file beside it,
then renamed).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Final

from rig.sequence.records import NO_STEP, CaseRecord, MeasurementRecord, StepRecord
from rig.sequence.report import ReportError
from rig.sequence.verdict import Verdict

OUTCOME: Final[Mapping[Verdict, str]] = {
    Verdict.PASS: "passed",
    Verdict.FAIL: "failure",
    Verdict.INCONCLUSIVE: "failure",
    Verdict.ERROR: "error",
    Verdict.ABORTED: "error",
    Verdict.SKIPPED: "skipped",
}
"""The JUnit outcome (the ``<testcase>`` child element, or ``"passed"``) of each case verdict."""

_NOT_XML: Final = re.compile("[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def _xml_text(text: str) -> str:
    """``text`` with every character XML 1.0 cannot hold written as an escape sequence."""
    return _NOT_XML.sub(
        lambda m: f"\\x{ord(m[0]):02x}" if ord(m[0]) < 0x100 else f"\\u{ord(m[0]):04x}", text
    )


def _seconds(ns: int) -> str:
    return f"{max(ns, 0) / 1e9:.3f}"


def _value(value: float, unit: str) -> str:
    text = f"{value:.6g}" if math.isfinite(value) else str(value).lower()
    return f"{text} {unit}" if unit else text


def _measurement_line(m: MeasurementRecord, steps: Mapping[int, StepRecord]) -> str:
    where = ""
    if m.step != NO_STEP:
        step = steps.get(m.step)
        where = f' (step {m.step} "{step.name}")' if step is not None else f" (step {m.step})"
    limits = f"limits {m.limits}" if m.limits else "no limits"
    note = f": {m.message}" if m.message else ""
    return f"{m.name} = {_value(m.value, m.unit)}, {limits}, {m.verdict.value}{where}{note}"


def _step_line(s: StepRecord) -> str:
    attempt = f" attempt {s.attempt}" if s.attempt != 1 else ""
    note = f": {s.message}" if s.message else ""
    return (
        f'step {s.index} {s.kind} "{s.name}"{attempt} {s.verdict.value} '
        f"[{_seconds(s.t_start_ns)} .. {_seconds(s.t_end_ns)} s]{note}"
    )


def _problems(case: CaseRecord) -> list[str]:
    """Every failed, errored or inconclusive measurement and step of ``case``, one line each."""
    bad = {Verdict.FAIL, Verdict.ERROR, Verdict.ABORTED, Verdict.INCONCLUSIVE}
    steps = {s.index: s for s in case.steps}
    lines = [_measurement_line(m, steps) for m in case.measurements if m.verdict in bad]
    measured_steps = {m.step for m in case.measurements if m.verdict in bad}
    lines += [
        _step_line(s)
        for s in case.steps
        if s.verdict in bad and (s.index not in measured_steps or s.message)
    ]
    return lines


def _outcome_message(case: CaseRecord, problems: Sequence[str]) -> str:
    if case.verdict in (Verdict.ERROR, Verdict.ABORTED) and case.error:
        return case.error
    if problems:
        more = f" (+{len(problems) - 1} more)" if len(problems) > 1 else ""
        return problems[0] + more
    if case.error:
        return case.error
    if case.verdict is Verdict.INCONCLUSIVE:
        return "inconclusive: nothing was measured"
    return str(case.verdict.value)


def _properties(case: CaseRecord) -> list[tuple[str, str]]:
    props = [("case.verdict", case.verdict.value)]
    props += [(f"case.param.{k}", v) for k, v in case.params.items()]
    if case.tags:
        props.append(("case.tags", ", ".join(case.tags)))
    seen: dict[str, int] = {}
    for m in case.measurements:
        seen[m.name] = seen.get(m.name, 0) + 1
        name = m.name if seen[m.name] == 1 else f"{m.name} #{seen[m.name]}"
        limits = f" [{m.limits}]" if m.limits else ""
        props.append((name, f"{_value(m.value, m.unit)}{limits} {m.verdict.value}"))
    return props


def _testcase(case: CaseRecord, suite: str) -> ET.Element:
    el = ET.Element(
        "testcase",
        {
            "classname": _xml_text(suite),
            "name": _xml_text(case.id),
            "time": _seconds(case.t_end_ns - case.t_start_ns),
        },
    )
    props = ET.SubElement(el, "properties")
    for name, value in _properties(case):
        ET.SubElement(props, "property", {"name": _xml_text(name), "value": _xml_text(value)})
    outcome = OUTCOME[case.verdict]
    problems = _problems(case)
    if outcome != "passed":
        child = ET.SubElement(
            el,
            outcome,
            {"type": case.verdict.value, "message": _xml_text(_outcome_message(case, problems))},
        )
        body = ([case.error] if case.error else []) + problems
        if body:
            child.text = _xml_text("\n".join(body))
    steps = {s.index: s for s in case.steps}
    log = [_step_line(s) for s in case.steps] + [
        _measurement_line(m, steps) for m in case.measurements
    ]
    if log:
        ET.SubElement(el, "system-out").text = _xml_text("\n".join(log))
    return el


def junit_tree(
    cases: Sequence[CaseRecord], *, suite: str, timestamp: dt.datetime | None = None
) -> ET.ElementTree:
    """The JUnit document of ``cases`` as one ``testsuite`` named ``suite`` (see the module doc).

    ``timestamp`` (the wall time the run started) becomes the suite's ``timestamp`` attribute
    (ISO 8601, seconds, no zone: the form the common schemas accept); records only hold schedule
    time, so without it the attribute is left out.
    """
    counts = {outcome: 0 for outcome in ("failure", "error", "skipped")}
    for case in cases:
        outcome = OUTCOME[case.verdict]
        if outcome in counts:
            counts[outcome] += 1
    total = _seconds(sum(max(c.t_end_ns - c.t_start_ns, 0) for c in cases))
    totals = {
        "tests": str(len(cases)),
        "failures": str(counts["failure"]),
        "errors": str(counts["error"]),
        "skipped": str(counts["skipped"]),
        "time": total,
    }
    root = ET.Element("testsuites", {"name": _xml_text(suite), **totals})
    suite_attrs = {"name": _xml_text(suite), **totals}
    if timestamp is not None:
        suite_attrs["timestamp"] = timestamp.replace(tzinfo=None, microsecond=0).isoformat()
    suite_el = ET.SubElement(root, "testsuite", suite_attrs)
    for case in cases:
        suite_el.append(_testcase(case, suite))
    tree = ET.ElementTree(root)
    ET.indent(tree)
    return tree


def write_junit(
    cases: Sequence[CaseRecord],
    path: str | Path,
    *,
    suite: str,
    timestamp: dt.datetime | None = None,
) -> Path:
    """Write the JUnit XML of ``cases`` to ``path`` (UTF-8, whole or not at all); returns the path.

    A file that cannot be written is one :class:`~rig.sequence.report.ReportError` line naming it.
    """
    out = Path(path)
    tree = junit_tree(cases, suite=suite, timestamp=timestamp)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        with tmp.open("wb") as f:
            tree.write(f, encoding="utf-8", xml_declaration=True)
            f.write(b"\n")
        os.replace(tmp, out)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise ReportError(f'cannot write JUnit XML "{out}": {exc.strerror or exc}') from None
    return out


__all__ = ["OUTCOME", "junit_tree", "write_junit"]
