"""pytest plugin (entry point ``pytest11``: ``rig_sequences``): test sequences as pytest items.

``pytest sequences/`` collects every ``*.seq.yaml`` and makes one item per case id (a sequence at
one point of its ``parameters:`` grid, e.g. ``emfs_fuel.seq.yaml::emfs_fuel[pla_deg=30]``), so
pytest's own reporting, ``-k`` (which also matches a case's tags) and ``--junitxml`` work; each
measurement becomes a JUnit property of its item. Every item runs its case on a virtual bus of its
own (``local:`` channel), so items never hear each other.

- PASS passes; SKIPPED skips; FAIL and INCONCLUSIVE fail with the failed measurements (value and
  limits) and steps, one a line, no traceback; ERROR fails with the rig's one-line error;
  ABORTED (Ctrl-C) stops the session as pytest's own Ctrl-C does.
- A malformed sequence is a collection error of its file: the one ``file:line:col`` line.
- ``--rig-log-dir DIR`` keeps one MCAP log per item.

The ``rig`` fixture is a factory for a user's own Python tests: ``rig(config, **kw)`` builds a
:class:`rig.loop.Rig` (virtual bus of its own, no log unless asked) and closes it at teardown::

    def test_tracking(rig):
        r = rig("configs/emfs_fuel.yaml", clock="virtual")
        with Case(r, "tracking") as case:
            ...

Nothing is collected from a directory without ``*.seq.yaml`` files, so a project's own test run is
unchanged by installing the rig.
"""

from __future__ import annotations

import itertools
import os
import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import pytest

from rig.errors import RigError

if TYPE_CHECKING:
    from _pytest._code.code import ExceptionInfo, TerminalRepr

    from rig.clock import Clock
    from rig.config import RigConfig
    from rig.loop import Rig
    from rig.sequence.file import CasePlan
    from rig.sinks import Sink

SUFFIX = ".seq.yaml"
_COUNTER = itertools.count(1)


class CaseFailed(AssertionError):
    """A case whose verdict is FAIL or INCONCLUSIVE: its text is what went wrong, one line each."""


class CaseErrored(RigError):
    """A case whose verdict is ERROR: the rig or the sequence broke while it ran."""


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("rig", "rig test sequences (*.seq.yaml)")
    group.addoption("--rig-log-dir", metavar="DIR", default=None,
                    help="write one MCAP log per sequence item into DIR, named after its case id")


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> SequenceFile | None:
    if file_path.name.endswith(SUFFIX):
        return SequenceFile.from_parent(parent, path=file_path)
    return None


class SequenceFile(pytest.File):
    """A ``*.seq.yaml`` file: one :class:`SequenceItem` per case id."""

    def collect(self) -> Iterator[SequenceItem]:
        from rig.sequence.file import expand, load_sequence

        for plan in expand(load_sequence(self.path)):
            yield SequenceItem.from_parent(self, name=plan.id, plan=plan)

    def repr_failure(self, excinfo: ExceptionInfo[BaseException]) -> str | TerminalRepr:  # type: ignore[override]  # as pytest.Collector
        if isinstance(excinfo.value, RigError):  # a malformed sequence: its one line, no traceback
            return str(excinfo.value)
        return super().repr_failure(excinfo)


class SequenceItem(pytest.Item):
    """One case of a sequence file, run by :func:`rig.sequence.file.run_case` on a bus of its own."""

    def __init__(self, *, plan: CasePlan, **kw: Any) -> None:
        super().__init__(**kw)
        self.plan = plan
        self.extra_keyword_matches.update(plan.tags)

    def runtest(self) -> None:
        from rig.cli.test import log_names, problems
        from rig.sequence.file import run_case
        from rig.sequence.verdict import Verdict

        log_dir = self.config.getoption("rig_log_dir")
        log_path: Path | bool = False
        if log_dir:
            Path(log_dir).mkdir(parents=True, exist_ok=True)
            log_path = Path(log_dir) / log_names([self.plan.id])[0]
        channel = f"pytest-{os.getpid()}-{next(_COUNTER)}-{uuid.uuid4().hex[:8]}"
        result = run_case(self.plan, channel=channel, log_path=log_path)
        record = result.record
        self.user_properties.append(("verdict", record.verdict.value))
        for m in record.measurements:
            limits = f" [{m.limits}]" if m.limits else ""
            unit = f" {m.unit}" if m.unit else ""
            self.user_properties.append((m.name, f"{m.value:.6g}{unit}{limits} {m.verdict.value}"))
        if result.log_path is not None:
            self.user_properties.append(("log", str(result.log_path)))
        if record.verdict is Verdict.PASS:
            return
        if record.verdict is Verdict.SKIPPED:
            pytest.skip(record.error or "skipped by the sequence")
        if record.verdict is Verdict.ABORTED:
            raise KeyboardInterrupt(record.error or "aborted")
        lines = problems(record)
        head = f"{record.id}: {record.verdict.value}"
        text = "\n".join([head, *(f"  {line}" for line in lines)])
        if record.verdict is Verdict.ERROR:
            raise CaseErrored(text)
        raise CaseFailed(text)

    def repr_failure(self, excinfo: ExceptionInfo[BaseException],
                     style: Any = None) -> str | TerminalRepr:
        if isinstance(excinfo.value, CaseFailed | RigError):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style)

    def reportinfo(self) -> tuple[Path, int | None, str]:
        return self.path, None, f"{self.plan.id} ({self.path.name})"


class RigFactory(Protocol):
    """The ``rig`` fixture: ``rig(config, **kw) -> Rig``."""

    def __call__(self, config: str | Path | RigConfig, *, roles: Sequence[str] | None = None,
                 clock: str | Clock | None = None, bus: str | None = None,
                 log_path: str | Path | bool = False, sinks: Sequence[Sink] = ()) -> Rig: ...


@pytest.fixture
def rig() -> Iterator[RigFactory]:
    """A factory of built rigs, each on a virtual bus of its own (``bus`` overrides it), without a
    log unless ``log_path`` is given; ``clock`` a :class:`rig.clock.Clock` or ``"virtual"`` /
    ``"wall"`` (default: the config's). Every rig it made is closed at the test's teardown."""
    from rig.clock import make_clock
    from rig.config import load_config
    from rig.loop import Rig

    made: list[Rig] = []

    def build(config: str | Path | RigConfig, *, roles: Sequence[str] | None = None,
              clock: str | Clock | None = None, bus: str | None = None,
              log_path: str | Path | bool = False, sinks: Sequence[Sink] = ()) -> Rig:
        cfg = load_config(config) if isinstance(config, str | Path) else config
        channel = f"local:pytest-rig-{os.getpid()}-{next(_COUNTER)}-{uuid.uuid4().hex[:8]}"
        the_clock = make_clock(clock) if isinstance(clock, str) else clock
        r = Rig(cfg, roles=roles, clock=the_clock, bus=bus or channel, log_path=log_path, sinks=sinks)
        made.append(r)
        return r

    try:
        yield build
    finally:
        errors: list[BaseException] = []
        for r in reversed(made):
            try:
                r.close()
            except Exception as exc:
                errors.append(exc)
        if errors:
            raise errors[0]


__all__ = ["CaseErrored", "CaseFailed", "RigFactory", "SequenceFile", "SequenceItem", "rig"]
