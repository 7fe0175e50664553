"""``rig plot``: PNG panels from a run log (rig/plot.py, rig/cli/plot.py), on a short virtual-time
FHEV run and on small logs written here; layout files (configs/*.plot.yaml) and port units."""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

from rig.cli import main
from rig.clock import VirtualClock
from rig.config import load_config
from rig.errors import ConfigError, LogError
from rig.log.writer import RunLogWriter
from rig.loop import Rig
from rig.plot import (
    DPI,
    FIG_WIDTH_IN,
    PANEL_HEIGHT_IN,
    SHIPPED_LAYOUT_DIR,
    PlotDependencyError,
    build_plot,
    layout_for_config,
    load_layout,
    plot_run,
    resolve_layout,
)

ROOT = Path(__file__).resolve().parents[1]
FHEV = ROOT / "configs" / "fhev_plant.yaml"
FHEV_DBC = ROOT / "dbc" / "fhev_powertrain.dbc"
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


def one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("rig: error: "), err
    return err[0]


def test_default_layout_beside_the_runs_config(fhev_log: Path, tmp_path: Path) -> None:
    out = plot_run(fhev_log, tmp_path / "fhev.png")
    assert out == tmp_path / "fhev.png" and out.stat().st_size > 10_000
    # fhev_plant.yaml has no fhev_plant.plot.yaml: fhev_engine_start.plot.yaml lists it
    plot = build_plot(fhev_log)
    assert plot.layout == "fhev_engine_start"
    # no VCU ran: VCU_StartPhase is optional and left out silently; the engine state stays
    titles = [p.title for p in plot.panels]
    assert titles == ["Speeds", "Torques", "Clutch actuator", "Vehicle jerk", "Start sequence"]
    assert png_size(out) == expected_px(5) == plot.size_px
    assert not plot.missing and all(not p.missing for p in plot.panels)
    by_ref = {ln.ref: ln for p in plot.panels for ln in p.lines}
    # units: the DBC's, and the node ports' (from their ports/ records, else their name suffix)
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
    plot.close()
    plot.close()  # safe twice


def test_plot_imports_no_model(fhev_log: Path, tmp_path: Path) -> None:
    code = (
        "import sys; from rig.cli import main; rc = main(sys.argv[1:]); "
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('plant_models', 'controllers'));"
        " print('imported:', bad); raise SystemExit(rc or bool(bad))"
    )
    out = tmp_path / "sub.png"
    run = subprocess.run(
        [sys.executable, "-c", code, "plot", str(fhev_log), "-o", str(out)],
        capture_output=True, text=True, timeout=120, check=False,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert "imported: []" in run.stdout and out.stat().st_size > 10_000


def test_time_window_and_title(fhev_log: Path) -> None:
    with build_plot(fhev_log, layout="fhev_engine_start", t_from=5.5, t_to=7.5, title="start") as plot:
        for p in plot.panels:
            for ln in p.lines:
                assert ln.t and 5.5 <= ln.t[0] < 5.52 and 7.48 < ln.t[-1] <= 7.5
        assert plot.figure.axes[0].get_xlim() == (5.5, 7.5)
        assert plot.figure.get_suptitle() == "start"


def test_generic_series_one_panel_per_unit(
    fhev_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "generic.png"
    argv = ["plot", str(fhev_log), "-o", str(out)]
    argv += ["--signal", "ECM_Engine.Eng_Speed", "--signal", "ISG_Feedback.ISG_SpeedActual,VCU_Status.VCU_ClutchSlipSpeed"]
    for node in ("powertrain.jerk_mps3", "powertrain.slip_rpm", "powertrain.no_such_port"):
        argv += ["--node", node]
    assert main(argv) == 0
    stdout = capsys.readouterr()
    assert f"wrote {out}" in stdout.out and "series list: 2 panels" in stdout.out
    assert "rig plot: note: not in log: node:powertrain.no_such_port" in stdout.err
    assert png_size(out) == expected_px(2)
    plot = build_plot(
        fhev_log,
        series=[
            "ECM_Engine.Eng_Speed,ISG_Feedback.ISG_SpeedActual,VCU_Status.VCU_ClutchSlipSpeed",
            "node:powertrain.jerk_mps3,/nodes/powertrain.slip_rpm,node:powertrain.no_such_port",
        ],
    )
    assert plot.layout == ""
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
    plot.close()


def test_log_without_the_signals_is_one_line_error(
    fhev_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(LogError) as err:
        plot_run(fhev_log, tmp_path / "x.png", layout="emfs_fuel")
    text = str(err.value)
    assert "\n" not in text and "none of the series" in text and "EMFS_Fuel.FuelFlow" in text
    assert not (tmp_path / "x.png").exists()
    assert main(["plot", str(fhev_log), "--layout", "emfs_fuel"]) == 2
    assert "none of the series" in one_error_line(capsys)
    # a window with no samples
    with pytest.raises(LogError, match=r"no samples .* between 20 s and 30 s"):
        build_plot(fhev_log, t_from=20.0, t_to=30.0)


def test_bad_specs_and_files(fhev_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ConfigError, match='unknown plot layout "nope": not a layout file'):
        build_plot(fhev_log, layout="nope")
    with pytest.raises(ConfigError, match=r"expected Message\.Signal"):
        build_plot(fhev_log, series=["Eng_Speed,"])
    with pytest.raises(ConfigError, match="is empty"):
        build_plot(fhev_log, t_from=3.0, t_to=2.0)
    with pytest.raises(ConfigError, match=r"nope\.plot\.yaml: cannot read plot layout"):
        build_plot(fhev_log, layout=str(tmp_path / "nope.plot.yaml"))
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not a log")
    with pytest.raises(LogError, match="not an MCAP file"):
        build_plot(bad)
    assert main(["plot", str(fhev_log), "--layout", "emfs_fuel", "--signal", "ECM_Engine.Eng_Speed"]) == 2
    assert "not both" in one_error_line(capsys)
    assert main(["plot", str(fhev_log), "-o", str(fhev_log)]) == 2
    assert "output would overwrite the log" in one_error_line(capsys)


def test_matplotlib_missing_is_one_line(
    fhev_log: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(PlotDependencyError, match=r"pip install 'hil-rig\[plot\]'"):
        plot_run(fhev_log, tmp_path / "x.png")
    assert main(["plot", str(fhev_log), "-o", str(tmp_path / "x.png")]) == 2
    assert "pip install 'hil-rig[plot]'" in one_error_line(capsys)


# ---------------------------------------------------------------------- layout files
def test_shipped_layouts_and_their_configs() -> None:
    assert SHIPPED_LAYOUT_DIR == ROOT / "configs"
    fhev = load_layout(ROOT / "configs" / "fhev_engine_start.plot.yaml")
    assert fhev.name == "fhev_engine_start" and fhev.configs == ("fhev_plant.yaml",)
    assert [p.title for p in fhev.panels][-1] == "Start sequence"
    start = fhev.panels[-1].series[0]
    assert start.ref == "VCU_Status.VCU_StartPhase" and start.step and start.optional
    assert fhev.panels[0].series[0].ref == "ECM_Engine.Eng_Speed|node:powertrain.engine_speed_rpm"
    assert fhev.panels[0].series[0].label == "engine" and not fhev.panels[0].series[0].step
    # each shipped config's runs get the layout they got by run name before the layouts were files
    expected = {
        "fhev_engine_start.yaml": "fhev_engine_start",
        "fhev_plant.yaml": "fhev_engine_start",
        "emfs_fuel.yaml": "emfs_fuel",
        "emfs_full.yaml": "emfs_fuel",
    }
    for config, name in expected.items():
        layout = layout_for_config(ROOT / "configs" / config)
        assert layout is not None and layout.name == name, config
        assert resolve_layout(name) == layout
    assert layout_for_config(ROOT / "configs" / "no_such.yaml") is None
    assert layout_for_config(ROOT / "no_such_dir" / "x.yaml") is None


LAYOUT_OK = """
panels:
  - title: Speeds
    series:
      - {ref: "ECM_Engine.Eng_Speed|node:pt.speed_rpm", label: engine}
"""


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (LAYOUT_OK + "colour: red\n", r': unknown key "colour" \(keys: configs, panels\)\.$'),
        (LAYOUT_OK.replace("label: engine", "labl: engine"), r': panels\[0\]\.series\[0\]: unknown key "labl" \(keys: ref, label, step, optional\)\.$'),
        (LAYOUT_OK.replace("ECM_Engine.Eng_Speed|", "Eng_Speed|"), r': panels\[0\]\.series\[0\]\.ref: expected Message\.Signal or node:node\.port .*but got "Eng_Speed\|node:pt\.speed_rpm"\.$'),
        (LAYOUT_OK.replace("|node:pt.speed_rpm", "|"), r": panels\[0\]\.series\[0\]\.ref: expected"),
        (LAYOUT_OK.replace("label: engine", "step: yes please"), r": panels\[0\]\.series\[0\]\.step: must be a bool, but got 'yes please'\.$"),
        (LAYOUT_OK.replace("label: engine", "label: 3"), r": panels\[0\]\.series\[0\]\.label: must be a str, but got 3\.$"),
        (LAYOUT_OK.replace("    series:\n      - {ref: \"ECM_Engine.Eng_Speed|node:pt.speed_rpm\", label: engine}\n", "    series: []\n"), r": panels\[0\]\.series: must be a non-empty list, but got \[\]\.$"),
        (LAYOUT_OK.replace("  - title: Speeds\n", "  - quantity: speed\n"), r': panels\[0\]: missing key "title"\.$'),
        ("configs: [a.yaml]\n", r': missing key "panels"\.$'),
        ("panels: 3\n", r": panels: must be a non-empty list, but got 3\.$"),
        ("- a\n- b\n", r": must be a mapping with keys configs, panels, but got \['a', 'b'\]\.$"),
        (LAYOUT_OK + "configs: fhev.yaml\n", r": configs: must be a list of config file names, but got 'fhev.yaml'\.$"),
        ("panels: [\n", r": YAML error at line 2"),
    ],
)
def test_bad_layout_is_one_line_naming_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "x.plot.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_layout(path)
    line = str(err.value)
    assert "\n" not in line and line.startswith(str(path))
    assert re.search(message, line), line


def test_good_layout_file(tmp_path: Path) -> None:
    path = tmp_path / "mine.plot.yaml"
    path.write_text(LAYOUT_OK)
    layout = load_layout(path)
    assert layout.name == "mine" and layout.path == path and layout.configs == ()
    (panel,) = layout.panels
    assert panel.title == "Speeds" and panel.quantity == ""
    assert [(s.ref, s.label, s.step, s.optional) for s in panel.series] == [
        ("ECM_Engine.Eng_Speed|node:pt.speed_rpm", "engine", False, False)
    ]
    assert resolve_layout(str(path)) == layout == resolve_layout(path)


# ---------------------------------------------------------------------- small logs written here
def write_log(
    path: Path,
    *,
    config: str | None,
    ports: dict[str, dict[str, str]] | None = None,
    dbc: bool = True,
) -> Path:
    """A log of 1 s: ECM_Engine signals and /nodes/pt, /nodes/legacy samples every 10 ms."""
    with RunLogWriter(path) as log:
        run = {"name": "mini", "roles": "plant", "clock": "virtual"}
        if config is not None:
            run["config"] = config
        log.add_metadata("run", run)
        for name, record in (ports or {}).items():
            log.add_metadata(f"ports/{name}", record)
        if dbc:
            log.add_attachment(f"dbc/{FHEV_DBC.name}", FHEV_DBC.read_bytes(), media_type="application/x-dbc")
        for i in range(101):
            t_ns = i * 10_000_000
            log.signals(t_ns, "ECM_Engine", {"Eng_Speed": 8.0 * i, "Eng_State": "RUNNING" if i > 50 else "OFF"})
            log.node(t_ns, "pt", {"speed_rpm": 8.0 * i, "odd_pct": 1.0, "flow": 2.0, "bad_bar": 3.0, "flag": i % 2})
            log.node(t_ns, "legacy", {"p_bar": 1.0, "x": 0.5})
    return path


def port(unit: str, direction: str = "output", signal: str = "") -> str:
    return json.dumps({"direction": direction, "unit": unit, "signal": signal})


def test_node_units_from_ports_records(tmp_path: Path) -> None:
    ports = {
        "pt": {
            "speed_rpm": port("r/min", signal="ECM_Engine.Eng_Speed"),  # normalized
            "odd_pct": port("bar"),  # the record wins over the suffix
            "flow": port("L/min", direction="input"),  # no suffix at all
            "flag": port("-"),  # dimensionless
            "bad_bar": "not json",  # a malformed entry costs only its unit: the suffix's
        }
    }
    log = write_log(tmp_path / "u.mcap", config=None, ports=ports)
    series = ["ECM_Engine.Eng_Speed,ECM_Engine.Eng_State", "node:pt.speed_rpm,node:pt.odd_pct,node:pt.flow",
              "node:pt.flag,node:pt.bad_bar,node:legacy.p_bar,node:legacy.x"]
    with build_plot(log, series=series) as plot:
        units = {ln.ref: ln.unit for p in plot.panels for ln in p.lines}
        assert units == {
            "ECM_Engine.Eng_Speed": "rpm",  # the DBC attachment's
            "ECM_Engine.Eng_State": "",
            "node:pt.speed_rpm": "rpm",
            "node:pt.odd_pct": "bar",
            "node:pt.flow": "L/min",
            "node:pt.flag": "",
            "node:pt.bad_bar": "bar",
            "node:legacy.p_bar": "bar",  # no ports/legacy record (an older log): the suffix
            "node:legacy.x": "",
        }
        assert [p.title for p in plot.panels] == ["unit: rpm", "no unit", "unit: bar", "unit: L/min"]
        state = next(ln for p in plot.panels for ln in p.lines if ln.ref == "ECM_Engine.Eng_State")
        assert state.step and state.choices and state.v[0] != state.v[-1]
        assert plot.layout == "" and not plot.problems


def test_units_of_an_older_log_from_suffixes(tmp_path: Path) -> None:
    log = write_log(tmp_path / "old.mcap", config=None, dbc=False)
    with build_plot(log, series=["node:pt.speed_rpm,node:pt.odd_pct,node:pt.flow,ECM_Engine.Eng_Speed"]) as plot:
        units = {ln.ref: ln.unit for p in plot.panels for ln in p.lines}
    assert units == {"node:pt.speed_rpm": "rpm", "node:pt.odd_pct": "%", "node:pt.flow": "", "ECM_Engine.Eng_Speed": ""}


def test_layout_found_beside_the_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfgs = tmp_path / "cfg"
    cfgs.mkdir()
    (cfgs / "mini.plot.yaml").write_text(
        "configs: [other.yaml]\npanels:\n  - {title: Engine, quantity: speed, series: [{ref: \"ECM_Engine.Eng_Speed\", label: eng}]}\n"
    )
    (cfgs / "second.plot.yaml").write_text(
        "panels:\n  - {title: Pt, series: [{ref: \"node:pt.speed_rpm\"}, {ref: \"node:pt.flow\"}]}\n"
    )
    # <stem>.plot.yaml beside the config (the config itself need not exist any more)
    log = write_log(tmp_path / "a.mcap", config=str(cfgs / "mini.yaml"))
    out = tmp_path / "a.png"
    assert main(["plot", str(log), "-o", str(out)]) == 0
    assert "(layout mini: 1 panels, 1 series" in capsys.readouterr().out and png_size(out) == expected_px(1)
    # a layout there listing the config
    log_b = write_log(tmp_path / "b.mcap", config=str(cfgs / "other.yaml"))
    with build_plot(log_b) as plot:
        assert plot.layout == "mini" and [p.title for p in plot.panels] == ["Engine"]
    # --layout FILE overrides it
    assert main(["plot", str(log_b), "--layout", str(cfgs / "second.plot.yaml")]) == 0
    assert "(layout second: 1 panels, 2 series" in capsys.readouterr().out
    assert (tmp_path / "b.png").exists()
    # none found: one line saying what to pass, no PNG
    log_c = write_log(tmp_path / "c.mcap", config=str(cfgs / "third.yaml"))
    assert main(["plot", str(log_c)]) == 2
    line = one_error_line(capsys)
    assert f"{log_c}: no plot layout for run \"mini\" (no third.plot.yaml beside its config {cfgs / 'third.yaml'}" in line
    assert "--layout FILE.plot.yaml" in line and not (tmp_path / "c.png").exists()
    log_d = write_log(tmp_path / "d.mcap", config=None)
    assert main(["plot", str(log_d)]) == 2
    assert "its metadata names no config" in one_error_line(capsys)
    # two layouts listing one config
    (cfgs / "second.plot.yaml").write_text((cfgs / "second.plot.yaml").read_text() + "configs: [other.yaml]\n")
    assert main(["plot", str(log_b)]) == 2
    line = one_error_line(capsys)
    assert "2 plot layouts list this config" in line and "mini.plot.yaml and " in line and "second.plot.yaml" in line


def test_step_boundaries_of_a_test_sequence_are_marked(tmp_path: Path) -> None:
    """A log of `rig test` carries /test/steps: the plot draws a dotted line at each step's start."""
    from rig.cli import main as rig_main
    from rig.log.reader import iter_messages
    from rig.plot import build_plot

    seq = Path(__file__).resolve().parents[1] / "sequences" / "emfs_fuel" / "feedback_loss.seq.yaml"
    assert rig_main(["test", str(seq), "--log-dir", str(tmp_path), "-q"]) == 0
    log = next(tmp_path.glob("*.mcap"))
    starts = {round(m["t_start_ns"] / 1e9, 6) for _, _, m in iter_messages(log, ["/test/steps"])}
    with build_plot(log, series=["EMFS_Fuel.FuelFlow"]) as plot:
        ax = plot.figure.axes[0]
        vertical = {round(line.get_xdata()[0], 6) for line in ax.lines if line.get_linestyle() == ":"}
    assert len(starts) >= 5 and vertical == starts
