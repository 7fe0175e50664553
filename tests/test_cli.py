"""The ``rig`` command end to end, in-process: exit codes and one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from rig.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_run_demo_then_log_info_and_exports(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "demo.mcap"
    assert main(["run", str(ROOT / "configs" / "emfs_fuel.yaml"), "--duration", "3", "--log", str(log)]) == 0
    out = capsys.readouterr().out
    assert "role plant: nodes fms, operator" in out and "lateness us" in out and str(log) in out
    assert main(["log", "info", str(log)]) == 0
    assert "/can/tx" in capsys.readouterr().out
    for fmt in ("csv", "candump", "asc"):
        dest = tmp_path / f"out.{fmt}"
        assert main(["log", "export", str(log), "--format", fmt, "-o", str(dest)]) == 0
        assert dest.stat().st_size > 0
    capsys.readouterr()


def test_bad_config_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "bad.yaml"
    text = (ROOT / "configs" / "emfs_fuel.yaml").read_text().replace("DECU_FuelCmd.FuelMeterCmd", "DECU_FuelCmd.Nope", 1)
    cfg.write_text(text.replace("../dbc/", str(ROOT / "dbc") + "/"))
    assert main(["run", str(cfg), "--no-log"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("rig: error: ") and 'unknown signal "Nope"' in err


def test_malformed_dbc_check_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    bad = sorted((ROOT / "tests" / "data").glob("bad_*.dbc"))
    assert bad
    assert main(["dbc", "check", str(bad[0])]) == 1
    assert main(["dbc", "check", *map(str, sorted((ROOT / "dbc").glob("*.dbc")))]) == 0
    capsys.readouterr()


def test_missing_log_is_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["log", "info", str(tmp_path / "nope.mcap")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "nope.mcap" in err


def test_version_prints_rig_python_can_and_cantools(capsys: pytest.CaptureFixture[str]) -> None:
    import can
    import cantools

    import rig

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code in (0, None)
    out = capsys.readouterr()
    assert out.err == ""
    assert out.out.splitlines() == [
        f"rig (hil-rig) {rig.__version__}",
        f"python-can {can.__version__}",
        f"cantools {cantools.__version__}",
    ]
