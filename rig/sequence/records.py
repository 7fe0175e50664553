"""Records of a test run: each measurement, each step (attempt) and each case, as taken.

Records are immutable and complete: the JUnit writer, the HTML report and the MCAP channels
``/test/steps`` and ``/test/measurements`` read nothing else. Times are the loop's schedule time
[ns] (``view.t_ns``); ``to_json()`` gives plain dicts (str, int, float, None, list, dict only; a
value that is not finite becomes ``None``, since JSON has no NaN).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from rig.sequence.verdict import Verdict

NO_STEP = -1
"""``MeasurementRecord.step`` of a measurement that belongs to the case, not to one step."""


def _json_number(value: float) -> float | None:
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class MeasurementRecord:
    """One measurement as judged.

    ``value`` [``unit``] is NaN when it could not be measured (``message`` says why); ``limits`` is
    the limits as text (``Limits.describe()``, e.g. ``"0 <= x <= 5"``); ``t_start_ns`` /
    ``t_end_ns`` the window it was taken over [ns] (equal for a value at an instant); ``step`` the
    index of its step in the case (:data:`NO_STEP` for one of the case itself).
    """

    name: str
    value: float
    unit: str
    limits: str
    verdict: Verdict
    t_start_ns: int
    t_end_ns: int
    step: int = NO_STEP
    message: str = ""

    def to_json(self) -> dict[str, Any]:
        """A plain dict: verdict as its lower-case name, a non-finite value as ``None``."""
        return {
            "name": self.name,
            "value": _json_number(self.value),
            "unit": self.unit,
            "limits": self.limits,
            "verdict": self.verdict.value,
            "t_start_ns": self.t_start_ns,
            "t_end_ns": self.t_end_ns,
            "step": self.step,
            "message": self.message,
        }


@dataclass(frozen=True)
class StepRecord:
    """One attempt of one step of a case.

    ``case`` is the case id; ``index`` the step's 0-based position in the case (setup, steps and
    teardown counted in the order they ran); ``kind`` the step kind (``"wait"``, ``"measure"``...);
    ``attempt`` 1-based (``retry: N`` keeps every attempt as its own record); ``message`` what
    happened, in one line ("" when nothing to say); ``t_start_ns`` / ``t_end_ns`` [ns].
    """

    case: str
    index: int
    name: str
    kind: str
    verdict: Verdict
    t_start_ns: int
    t_end_ns: int
    attempt: int = 1
    message: str = ""
    measurements: tuple[MeasurementRecord, ...] = ()

    @property
    def duration_s(self) -> float:
        """``t_end_ns - t_start_ns`` [s]."""
        return (self.t_end_ns - self.t_start_ns) / 1e9

    def to_json(self) -> dict[str, Any]:
        """A plain dict, its measurements as a list of their own dicts."""
        return {
            "case": self.case,
            "index": self.index,
            "name": self.name,
            "kind": self.kind,
            "verdict": self.verdict.value,
            "t_start_ns": self.t_start_ns,
            "t_end_ns": self.t_end_ns,
            "attempt": self.attempt,
            "message": self.message,
            "measurements": [m.to_json() for m in self.measurements],
        }


@dataclass(frozen=True)
class CaseRecord:
    """One test case: a sequence at one point of its parameter grid.

    ``id`` is unique in a run (e.g. ``"fhev_engine_start[torque_nm=60]"``); ``params`` the
    parameter point as text; ``steps`` every step attempt in the order run; ``measurements`` every
    measurement of the case in the order taken (those of its steps and those of the case itself,
    e.g. background constraints); ``error`` one line when the verdict is ``ERROR`` or ``ABORTED``
    ("" otherwise); ``t_start_ns`` / ``t_end_ns`` [ns].
    """

    id: str
    name: str
    params: Mapping[str, str]
    tags: tuple[str, ...]
    verdict: Verdict
    t_start_ns: int
    t_end_ns: int
    steps: tuple[StepRecord, ...] = ()
    measurements: tuple[MeasurementRecord, ...] = ()
    error: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))
        object.__setattr__(self, "tags", tuple(self.tags))

    @property
    def duration_s(self) -> float:
        """``t_end_ns - t_start_ns`` [s]."""
        return (self.t_end_ns - self.t_start_ns) / 1e9

    def to_json(self) -> dict[str, Any]:
        """A plain dict with its steps and measurements as lists of their own dicts; ``"case"`` is
        the id again, as every record on the ``/test/*`` channels names its case.
        """
        return {
            "case": self.id,
            "id": self.id,
            "name": self.name,
            "params": dict(self.params),
            "tags": list(self.tags),
            "verdict": self.verdict.value,
            "t_start_ns": self.t_start_ns,
            "t_end_ns": self.t_end_ns,
            "steps": [s.to_json() for s in self.steps],
            "measurements": [m.to_json() for m in self.measurements],
            "error": self.error,
        }


__all__ = ["NO_STEP", "CaseRecord", "MeasurementRecord", "StepRecord"]
