"""Verdicts of measurements, steps and cases, and the one rule that combines them.

The rule (:func:`combine`) is the only place that decides a case's verdict from its parts, so that a
failed measurement can never yield a passing step or case:

- nothing to judge (no verdicts at all) -> ``INCONCLUSIVE``: a case that measured nothing proves
  nothing;
- every part ``SKIPPED`` -> ``SKIPPED``;
- otherwise the skipped parts are left out and the worst of the rest wins, in the order
  ``ABORTED > ERROR > FAIL > INCONCLUSIVE > PASS``.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable


class Verdict(enum.Enum):
    """The outcome of a measurement, step or case; ``value`` is its lower-case name for JSON/JUnit."""

    PASS = "pass"
    """Every limit held."""
    FAIL = "fail"
    """The device under test broke a limit (a measurement outside its limits, a constraint broken)."""
    ERROR = "error"
    """The rig or the sequence broke (an exception, a lost bus, a worker thread died)."""
    SKIPPED = "skipped"
    """Not run (filtered out, or a precondition said so)."""
    INCONCLUSIVE = "inconclusive"
    """Ran, but proved nothing (no measurement, a precondition not met)."""
    ABORTED = "aborted"
    """Stopped from outside (Ctrl-C, a stop request) before it could finish."""

    @property
    def passed(self) -> bool:
        """True only for ``PASS``."""
        return self is Verdict.PASS


_RANK: dict[Verdict, int] = {
    Verdict.PASS: 0,
    Verdict.INCONCLUSIVE: 1,
    Verdict.FAIL: 2,
    Verdict.ERROR: 3,
    Verdict.ABORTED: 4,
}
"""Precedence of the verdicts that are not ``SKIPPED``: the highest wins."""


def combine(verdicts: Iterable[Verdict]) -> Verdict:
    """The verdict of a whole made of parts with ``verdicts`` (see the module docstring for the rule)."""
    worst: Verdict | None = None
    seen = False
    for verdict in verdicts:
        seen = True
        if verdict is Verdict.SKIPPED:
            continue
        if worst is None or _RANK[verdict] > _RANK[worst]:
            worst = verdict
    if worst is not None:
        return worst
    return Verdict.SKIPPED if seen else Verdict.INCONCLUSIVE


__all__ = ["Verdict", "combine"]
