"""The bad-input corpus of DBCs: ``tests/bad_input/dbc/*.dbc``.

Each file breaks one rule. Its first line says what the one-line error must
contain (``// expect: <substring>``, a DBC line comment); a file that cannot
start with a comment (binary, empty, a byte order mark) has a sidecar
``<name>.expect`` instead. For every file, as a user would meet it:

* ``rig dbc check FILE`` exits 1 (documented in ``rig/cli/dbc.py``: 0 no
  errors, 1 errors, 2 usage), prints one line per problem, each naming the file,
  exactly one error with the expected text, then the summary; no traceback;
* ``rig.dbc.load_checked_dbc`` (what ``rig run`` loads) raises that error as
  one DbcError line.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rig.cli import main
from rig.dbc import MAX_DBC_BYTES, load_checked_dbc
from rig.errors import DbcError

CORPUS = Path(__file__).resolve().parent / "bad_input" / "dbc"
CASES = sorted(CORPUS.glob("*.dbc"))
_EXPECT = "// expect: "


def _expected(path: Path) -> str:
    sidecar = path.with_suffix(".expect")
    if sidecar.exists():
        return sidecar.read_text(encoding="utf-8").strip()
    first = path.read_text(encoding="cp1252").split("\n", 1)[0]
    assert first.startswith(_EXPECT), f"{path.name}: first line must be '{_EXPECT}...'"
    return first[len(_EXPECT) :].strip()


def _check(capsys: pytest.CaptureFixture[str], *paths: str) -> tuple[int, list[str], str]:
    code = main(["dbc", "check", *paths])
    captured = capsys.readouterr()
    return code, captured.out.splitlines(), captured.err


def test_corpus_is_there() -> None:
    assert len(CASES) >= 25
    for sidecar in CORPUS.glob("*.expect"):
        assert sidecar.with_suffix(".dbc").exists(), f"{sidecar.name} has no .dbc"


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_rig_dbc_check_names_the_one_problem(
    path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    expected = _expected(path)
    code, lines, err = _check(capsys, str(path))
    assert code == 1, lines
    assert err == "" and "Traceback" not in "\n".join(lines)
    *problems, summary = lines
    assert summary.startswith("1 DBC file checked: 1 error, "), summary
    assert all(line.startswith(f"{path}: ") for line in problems), problems
    errors = [line for line in problems if ": warning: " not in line]
    assert len(errors) == 1, problems
    assert expected in errors[0], f"{expected!r} not in {errors[0]!r}"
    assert len(errors[0]) < len(str(path)) + 400


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_load_checked_dbc_raises_it(path: Path) -> None:
    with pytest.raises(DbcError) as info:
        load_checked_dbc(path)
    text = str(info.value)
    assert "\n" not in text and text.startswith(f"{path}: "), text
    assert _expected(path) in text


def test_all_at_once_one_line_each(capsys: pytest.CaptureFixture[str]) -> None:
    code, lines, err = _check(capsys, *map(str, CASES))
    assert (code, err) == (1, "")
    assert lines[-1].startswith(f"{len(CASES)} DBC files checked: {len(CASES)} errors, ")
    for path in CASES:
        assert (
            sum(line.startswith(f"{path}: ") and ": warning: " not in line for line in lines) == 1
        )


# ------------------------------------------------------------- inputs that are no file of the corpus


def test_directory_missing_file_and_huge_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    huge = tmp_path / "huge.dbc"
    with huge.open("wb") as stream:
        stream.truncate(MAX_DBC_BYTES + 1)
    missing = tmp_path / "missing.dbc"
    code, lines, err = _check(capsys, str(tmp_path), str(missing), str(huge))
    assert (code, err) == (1, "")
    assert lines == [
        f"{tmp_path}: cannot read DBC file: Is a directory",
        f"{missing}: cannot read DBC file: No such file or directory",
        f"{huge}: Expected a DBC file of at most {MAX_DBC_BYTES} bytes (16 MiB), but got more.",
        "3 DBC files checked: 3 errors, 0 warnings",
    ]


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_dev_zero(capsys: pytest.CaptureFixture[str]) -> None:
    code, lines, err = _check(capsys, "/dev/zero")
    assert (code, err) == (1, "")
    assert lines[0] == (
        f"/dev/zero: Expected a DBC file of at most {MAX_DBC_BYTES} bytes (16 MiB), but got more."
    )
    with pytest.raises(DbcError):
        load_checked_dbc("/dev/zero")


def test_usage_error_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["dbc", "check"])
    assert info.value.code == 2
    assert "the following arguments are required: files" in capsys.readouterr().err
