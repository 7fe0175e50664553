"""The bad-config corpus: ``rig run FILE`` on every file of ``tests/bad_input/configs/`` exits 2
with exactly one line ``rig: error: ...`` on stderr naming the file, never a traceback and never
a run.

A corpus file is a broken variant of a shipped config. Its header says what must happen::

    # expect: <a substring of the one error line>
    # args: <what follows FILE on the command line>    (optional; default --no-log; -q always)
    # names: <what the line names instead of FILE>     (optional: a command-line option, a log file)

Files are found by glob: a new broken config is one more file, and a new format's corpus one more
entry of :data:`CORPORA`.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from rig.cli import main
from rig.config import load_config
from rig.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "bad_input" / "configs"
CORPORA = (CORPUS,)  # the formats whose bad inputs go through ``rig run FILE``


@dataclass(frozen=True)
class Case:
    """One corpus file and what its header expects."""

    path: Path
    expect: str
    args: tuple[str, ...]
    names: str

    @classmethod
    def read(cls, path: Path) -> Case:
        head: dict[str, str] = {}
        with path.open("rb") as f:
            for raw in f:
                line = raw.decode("ascii").strip()  # the header is ASCII even where the rest is not UTF-8
                if not line.startswith("# ") or ":" not in line:
                    break
                key, _, value = line[2:].partition(":")
                if key not in ("expect", "args", "names"):
                    break
                head[key] = value.strip()
        assert head.get("expect"), f"{path}: the first line must be '# expect: <substring>'"
        args = tuple(shlex.split(head["args"])) if "args" in head else ("--no-log",)
        return cls(path, head["expect"], args, head.get("names", str(path)))

    def argv(self) -> list[str]:
        return ["run", str(self.path), *self.args, "-q"]


def corpus() -> list[Case]:
    return [Case.read(p) for d in CORPORA for p in sorted(d.glob("*.yaml"))]


def check_error_line(err: str, case: Case) -> None:
    assert "Traceback" not in err, err
    assert err.count("\n") == 1 and err.endswith("\n"), f"expected one line, got {err!r}"
    assert err.startswith("rig: error: "), err
    assert case.names in err, f"{case.names} not named in {err!r}"
    assert case.expect in err, f"{case.expect!r} not in {err!r}"


def test_the_corpus_is_there() -> None:
    cases = corpus()
    assert len(cases) >= 40
    assert len({c.path.name for c in cases}) == len(cases)


@pytest.mark.parametrize("case", corpus(), ids=lambda c: c.path.stem)
def test_bad_config_is_one_line_exit_2(
    case: Case, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)  # a log path that slipped through would land here
    started = time.monotonic()
    code = main(case.argv())
    elapsed = time.monotonic() - started
    captured = capsys.readouterr()
    assert code == 2, captured.err
    check_error_line(captured.err, case)
    assert not any(tmp_path.iterdir()), "nothing may be written"
    assert elapsed < 20.0


SUBPROCESS_CASES = (
    "dup_key_node_input.yaml",
    "billion_laughs_points.yaml",
    "not_utf8.yaml",
    "bus_receive_own_maybe.yaml",
    "log_placeholder_typo.yaml",
    "override_out_of_range.yaml",
)


def rig_subprocess(argv: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("PYTHONWARNINGS", None)
    return subprocess.run([sys.executable, "-m", "rig", *argv], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120, check=False)


@pytest.mark.parametrize("name", SUBPROCESS_CASES)
def test_bad_config_in_a_real_process(name: str, tmp_path: Path) -> None:
    case = Case.read(CORPUS / name)
    proc = rig_subprocess(case.argv(), tmp_path)
    assert proc.returncode == 2, proc.stderr
    check_error_line(proc.stderr, case)


def test_billion_laughs_fails_in_milliseconds() -> None:
    for name in ("billion_laughs_description.yaml", "billion_laughs_points.yaml"):
        started = time.perf_counter()
        with pytest.raises(ConfigError, match="aliases expand the document"):
            load_config(CORPUS / name)
        assert time.perf_counter() - started < 0.5


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda tmp: Path("/dev/zero"), "expected a rig config of at most 16777216 bytes, but got more"),
        (lambda tmp: tmp, "cannot read rig config: Is a directory"),
        (lambda tmp: tmp / "missing.yaml", "cannot read rig config: No such file or directory"),
    ],
    ids=["dev_zero", "directory", "missing"],
)
def test_unreadable_config_is_one_line(make: object, needle: str, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert callable(make)
    path = make(tmp_path)
    case = Case(Path(path), needle, ("--no-log",), str(path))
    assert main(case.argv()) == 2
    check_error_line(capsys.readouterr().err, case)


def test_huge_config_file_is_refused_without_reading_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    big = tmp_path / "big.yaml"
    with big.open("wb") as f:
        f.truncate(17 * 1024 * 1024)  # sparse: 17 MiB of NUL bytes
    case = Case(big, f"but got {17 * 1024 * 1024} bytes", ("--no-log",), str(big))
    assert main(case.argv()) == 2
    check_error_line(capsys.readouterr().err, case)


def test_dev_zero_in_a_real_process(tmp_path: Path) -> None:
    proc = rig_subprocess(["run", "/dev/zero", "--no-log", "-q"], tmp_path)
    assert proc.returncode == 2
    check_error_line(proc.stderr, Case(Path("/dev/zero"), "at most 16777216 bytes", (), "/dev/zero"))


@pytest.mark.parametrize("argv", [["log", "info"], ["log", "export"], ["plot"]], ids=" ".join)
def test_every_command_errors_with_rig_error(argv: list[str], tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "notes.mcap"
    bad.write_text("hello\n")  # the log tools used to print "rig log info: ..." for this
    assert main([*argv, str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rig: error: ") and err.count("\n") == 1 and str(bad) in err, err
