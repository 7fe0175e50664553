"""``rig plot``: PNG panels from a run log (rig/plot.py), on a short virtual-time FHEV run."""

from __future__ import annotations

import struct
import sys
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

from rig.clock import VirtualClock
from rig.config import load_config
from rig.errors import ConfigError, LogError
from rig.loop import Rig
from rig.plot import (
    DPI,
    FIG_WIDTH_IN,
    LAYOUTS,
    PANEL_HEIGHT_IN,
    PlotDependencyError,
    build_plot,
    main_plot,
    plot_run,
    resolve_spec,
)

ROOT = Path(__file__).resolve().parents[1]
FHEV = ROOT / "configs" / "fhev_plant.yaml"
DURATION_S = 8.0


@pytest.fixture(scope="module")
def fhev_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    log = tmp_path_factory.mktemp("plot") / "fhev.mcap"
    with Rig(load_config(FHEV), clock=VirtualClock(), bus="local:test-plot", log_path=log) as rig:
        rig.run(int(DURATION_S * 1e9))
    return log


def png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    w, h = struct.unpack(">II", head[16:24])
    return w, h


def expected_px(panels: int) -> tuple[int, int]:
    return round(FIG_WIDTH_IN * DPI), round((PANEL_HEIGHT_IN * panels + 1.0) * DPI)


def test_default_layout_from_run_name(fhev_log: Path, tmp_path: Path) -> None:
    out = plot_run(fhev_log, tmp_path / "fhev.png")
    assert out == tmp_path / "fhev.png" and out.stat().st_size > 10_000
    plot = build_plot(fhev_log)
    assert plot.layout == "fhev_engine_start"
    # no VCU ran: VCU_StartPhase is optional and left out silently; the engine state stays
    titles = [p.title for p in plot.panels]
    assert titles == ["Speeds", "Torques", "Clutch actuator", "Vehicle jerk", "Start sequence"]
    assert png_size(out) == expected_px(5) == plot.size_px
    assert not plot.missing and all(not p.missing for p in plot.panels)
    by_ref = {ln.ref: ln for p in plot.panels for ln in p.lines}
    # units: the DBC's, the model's ports (r/min -> rpm) and the powertrain's Port units
    assert by_ref["ECM_Engine.Eng_Speed"].unit == "rpm"
    assert by_ref["RIG_Vehicle.Veh_Speed"].unit == "km/h"
    assert by_ref["node:powertrain.clutch_torque_nm"].unit == "Nm"
    assert by_ref["node:powertrain.jerk_mps3"].unit == "m/s³"
    assert by_ref["ECM_Engine.Eng_State"].step and by_ref["ECM_Engine.Eng_State"].choices
    assert by_ref["HSV_ClutchFeedback.Clutch_PistonPosition"].unit == "mm"
    assert plot.panels[0].units == ["rpm", "km/h"]  # vehicle speed on the right-hand axis
    # time from the log start, to its end
    eng = by_ref["ECM_Engine.Eng_Speed"]
    assert eng.t[0] == 0.0 and DURATION_S - 0.02 < eng.t[-1] <= DURATION_S
    assert max(eng.v) > 200.0  # the engine start is in the picture
    assert plot.figure.axes[0].get_xlim() == pytest.approx((0.0, eng.t[-1]), abs=0.02)
    plot.figure.clear()


def test_time_window_and_title(fhev_log: Path) -> None:
    plot = build_plot(fhev_log, spec="fhev_engine_start", t_from=5.5, t_to=7.5, title="start")
    for p in plot.panels:
        for ln in p.lines:
            assert ln.t and 5.5 <= ln.t[0] < 5.52 and 7.48 < ln.t[-1] <= 7.5
    assert plot.figure.axes[0].get_xlim() == (5.5, 7.5)
    assert plot.figure.get_suptitle() == "start"
    plot.figure.clear()


def test_generic_series_one_panel_per_unit(
    fhev_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "generic.png"
    code = main_plot(
        str(fhev_log),
        str(out),
        None,
        ["ECM_Engine.Eng_Speed", "ISG_Feedback.ISG_SpeedActual,VCU_Status.VCU_ClutchSlipSpeed"],
        ["powertrain.jerk_mps3", "powertrain.slip_rpm", "powertrain.no_such_port"],
        None,
        None,
    )
    assert code == 0
    stdout = capsys.readouterr()
    assert f"wrote {out}" in stdout.out and "2 panels" in stdout.out
    assert png_size(out) == expected_px(2)
    plot = build_plot(
        fhev_log,
        spec="ECM_Engine.Eng_Speed,ISG_Feedback.ISG_SpeedActual,VCU_Status.VCU_ClutchSlipSpeed,"
        "node:powertrain.jerk_mps3,/nodes/powertrain.slip_rpm,node:powertrain.no_such_port",
    )
    assert [p.units for p in plot.panels] == [["rpm"], ["m/s³"]]
    assert [ln.ref for ln in plot.panels[0].lines] == [
        "ECM_Engine.Eng_Speed",
        "ISG_Feedback.ISG_SpeedActual",
        "node:powertrain.slip_rpm",
    ]
    # an absent signal of a known unit is noted in its panel's legend title, the rest on top
    assert plot.panels[0].missing == ["VCU_Status.VCU_ClutchSlipSpeed"]
    assert plot.missing == ["node:powertrain.no_such_port"]
    legends = [lg for a in plot.figure.axes if (lg := a.get_legend()) is not None]
    assert "not in log: VCU_Status.VCU_ClutchSlipSpeed" in legends[0].get_title().get_text()
    assert "not in log: node:powertrain.no_such_port" in plot.figure.get_suptitle()
    plot.figure.clear()


def test_log_without_the_signals_is_one_line_error(
    fhev_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(LogError) as err:
        plot_run(fhev_log, tmp_path / "x.png", spec="emfs_fuel")
    text = str(err.value)
    assert "\n" not in text and "none of the series" in text and "EMFS_Fuel.FuelFlow" in text
    assert not (tmp_path / "x.png").exists()
    assert main_plot(str(fhev_log), None, "emfs_fuel", None, None, None, None) == 2
    err_lines = capsys.readouterr().err.splitlines()
    assert len(err_lines) == 1 and err_lines[0].startswith("rig plot: ")
    # a window with no samples
    with pytest.raises(LogError, match=r"no samples .* between 20 s and 30 s"):
        build_plot(fhev_log, t_from=20.0, t_to=30.0)


def test_bad_specs_and_files(fhev_log: Path, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match='unknown plot layout "nope"'):
        build_plot(fhev_log, spec="nope")
    with pytest.raises(ConfigError, match=r"expected Message\.Signal"):
        build_plot(fhev_log, spec="Eng_Speed,")
    with pytest.raises(ConfigError, match="is empty"):
        build_plot(fhev_log, t_from=3.0, t_to=2.0)
    with pytest.raises(LogError, match='no plot layout for run "other"'):
        resolve_spec(None, "other", "x.mcap")
    assert resolve_spec(None, "emfs_fuel")[0] == "emfs_fuel"
    assert set(LAYOUTS) == {"fhev_engine_start", "emfs_fuel"}
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not a log")
    with pytest.raises(LogError, match="not an MCAP file"):
        build_plot(bad)
    assert (
        main_plot(str(fhev_log), None, "emfs_fuel", ["ECM_Engine.Eng_Speed"], None, None, None) == 2
    )


def test_matplotlib_missing_is_one_line(
    fhev_log: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(PlotDependencyError, match=r"pip install 'hil-rig\[plot\]'"):
        plot_run(fhev_log, tmp_path / "x.png")
    assert main_plot(str(fhev_log), str(tmp_path / "x.png"), None, None, None, None, None) == 2
    assert "pip install 'hil-rig[plot]'" in capsys.readouterr().err
