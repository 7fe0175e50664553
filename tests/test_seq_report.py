"""The HTML test report (rig.sequence.report): built from hand-made records, read back as HTML,
checked for external resources, and rendered in headless Chromium to a screenshot."""

from __future__ import annotations

import base64
import io
import math
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import pytest

from rig.errors import RigError
from rig.sequence.records import NO_STEP, CaseRecord, MeasurementRecord, StepRecord
from rig.sequence.report import VERDICT_COLOURS, ReportError, SeriesData, report_html, write_report
from rig.sequence.verdict import Verdict

MS = 1_000_000
S = 1_000_000_000
CHROMIUM = "/usr/bin/chromium"


# ---------------------------------------------------------------------- hand-made records
def _start_case(case_id: str, torque: str, transition_s: float, verdict: Verdict) -> CaseRecord:
    """An engine start: set the request, wait for Run, measure the transition and the jerk peak."""
    m_time = MeasurementRecord(
        "transition_time",
        transition_s,
        "s",
        "1.071 <= x <= 1.449",
        Verdict.PASS if 1.071 <= transition_s <= 1.449 else Verdict.FAIL,
        1 * S,
        1 * S + int(transition_s * S),
        2,
    )
    m_jerk = MeasurementRecord("peak_jerk", 5.9, "m/s³", "<= 8.25", Verdict.PASS, 1 * S, 3 * S, 2)
    m_e2e = MeasurementRecord("e2e_errors", 0.0, "", "== 0", Verdict.PASS, 0, 4 * S, NO_STEP)
    steps = (
        StepRecord(case_id, 0, "driver torque request", "set", Verdict.PASS, 0, 0),
        StepRecord(case_id, 1, "settle", "wait", Verdict.PASS, 0, 1 * S),
        StepRecord(
            case_id,
            2,
            "engine start",
            "measure",
            verdict,
            1 * S,
            3 * S,
            message="" if verdict is Verdict.PASS else "transition_time outside its limits",
            measurements=(m_time, m_jerk),
        ),
        StepRecord(case_id, 3, "hold electric", "hold", Verdict.PASS, 3 * S, 4 * S),
    )
    return CaseRecord(
        case_id,
        "fhev_engine_start",
        {"torque_nm": torque},
        ("fhev", "smoke"),
        verdict,
        0,
        4 * S,
        steps,
        (m_time, m_jerk, m_e2e),
    )


def _error_case() -> CaseRecord:
    steps = (
        StepRecord("emfs_full[drop]", 0, "drop EMFS_Actuators", "fault", Verdict.PASS, 0, 10 * MS),
        StepRecord(
            "emfs_full[drop]",
            1,
            "safe state",
            "wait_until",
            Verdict.ERROR,
            10 * MS,
            500 * MS,
            message="bus lost: local:x closed",
        ),
    )
    return CaseRecord(
        "emfs_full[drop]",
        "emfs_full",
        {"fault": "drop"},
        (),
        Verdict.ERROR,
        0,
        500 * MS,
        steps,
        (),
        error="RunError: the bus local:x was closed during step 1",
    )


def _series(transition_s: float) -> dict[str, SeriesData]:
    t = [i * 0.01 for i in range(401)]
    speed = [
        0.0 if x < 1.0 else 800.0 * (1.0 - math.exp(-(x - 1.0) / (transition_s / 3))) for x in t
    ]
    jerk = [0.0 if x < 1.0 else 5.9 * math.exp(-(x - 1.0) * 3) * math.sin((x - 1.0) * 9) for x in t]
    mode = [0.0 if x < 1.0 else (1.0 if x < 1.0 + transition_s else 2.0) for x in t]
    return {
        "ECM_Engine.Eng_Speed": SeriesData(t, speed, "rpm"),
        "node:powertrain.jerk_mps3": SeriesData(t, jerk, "m/s³"),
        "VCU_Status.VCU_StartPhase": SeriesData(t, mode, ""),
    }


CASES = (
    _start_case("fhev_engine_start[torque_nm=40]", "40", 1.21, Verdict.PASS),
    _start_case("fhev_engine_start[torque_nm=80]", "80", 1.62, Verdict.FAIL),
    _error_case(),
    CaseRecord("emfs_fuel[skip]", "emfs_fuel", {}, ("hil",), Verdict.SKIPPED, 0, 0, error=""),
)
SERIES = {
    "fhev_engine_start[torque_nm=40]": _series(1.21),
    "fhev_engine_start[torque_nm=80]": _series(1.62),
}


# ---------------------------------------------------------------------- HTML read back
class _Doc(HTMLParser):
    """Every start tag with its attributes, the text of each table cell, and all text."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.rows: dict[str, list[list[str]]] = {}
        self.text: list[str] = []
        self._table: str | None = None
        self._row: list[str] | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag == "table":
            self._table = a.get("class") or ""
            self.rows.setdefault(self._table, [])
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._row is not None and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._table is not None and self._row is not None:
            self.rows[self._table].append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data: str) -> None:
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)


def _parse(text: str) -> _Doc:
    doc = _Doc()
    doc.feed(text)
    doc.close()
    return doc


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("matplotlib")
    path = tmp_path_factory.mktemp("report") / "report.html"
    assert write_report(CASES, path, title="FHEV & EMFS <nightly>", series=SERIES) == path
    return path


def test_summary_table_has_every_case_with_its_verdict_and_duration(report: Path) -> None:
    doc = _parse(report.read_text(encoding="utf-8"))
    head, *rows = doc.rows["summary"]
    assert head[:6] == ["#", "case", "parameters", "tags", "verdict", "duration [s]"]
    assert [(r[1], r[2], r[4], r[5]) for r in rows] == [
        ("fhev_engine_start[torque_nm=40]", "torque_nm=40", "PASS", "4.000"),
        ("fhev_engine_start[torque_nm=80]", "torque_nm=80", "FAIL", "4.000"),
        ("emfs_full[drop]", "fault=drop", "ERROR", "0.500"),
        ("emfs_fuel[skip]", "", "SKIPPED", "0.000"),
    ]
    assert rows[1][7] == "1 / 3"  # failed / measurements
    # the overall verdict is the worst: the error case
    badges = [
        a.get("class") for t, a in doc.tags if t == "span" and "badge" in (a.get("class") or "")
    ]
    assert badges[0] == "badge v-error"


def test_title_is_escaped(report: Path) -> None:
    text = report.read_text(encoding="utf-8")
    assert "<title>FHEV &amp; EMFS &lt;nightly&gt;</title>" in text
    assert "<nightly>" not in text


def test_steps_and_measurements_of_each_case(report: Path) -> None:
    doc = _parse(report.read_text(encoding="utf-8"))
    steps = doc.rows["steps"]  # every steps table in order: the header row starts each
    heads = [i for i, r in enumerate(steps) if r[0] == "#"]
    assert len(heads) == 3  # the skipped case has no steps
    failed_case = steps[heads[1] + 1 : heads[2]]
    assert [r[1] for r in failed_case] == [
        "driver torque request",
        "settle",
        "engine start",
        "hold electric",
    ]
    assert failed_case[2][4] == "FAIL"
    assert failed_case[2][5:8] == ["1.000", "3.000", "2.000"]
    assert failed_case[2][8] == "transition_time outside its limits"
    meas = doc.rows["measurements"]
    failed = [r for r in meas if r[0] == "transition_time" and r[5] == "FAIL"]
    assert failed == [
        [
            "transition_time",
            "2 engine start",
            "1.62",
            "s",
            "1.071 <= x <= 1.449",
            "FAIL",
            "1.000 – 2.620",
            "",
        ]
    ]
    e2e = [r for r in meas if r[0] == "e2e_errors"]
    assert e2e[0][1] == "case" and e2e[0][2] == "0"
    # the error case says what broke
    assert "RunError: the bus local:x was closed during step 1" in "".join(doc.text)


def test_self_contained_no_external_resources_no_script(report: Path) -> None:
    doc = _parse(report.read_text(encoding="utf-8"))
    tags = {t for t, _ in doc.tags}
    assert not tags & {"script", "link", "iframe", "object", "embed", "base"}
    for tag, attrs in doc.tags:
        for name, value in attrs.items():
            if name in ("src", "href", "action", "srcset", "poster", "data"):
                assert value is not None and value.startswith(("data:", "#")), (tag, name, value)
            assert not name.startswith("on"), (tag, name)  # no inline event handlers
    text = report.read_text(encoding="utf-8")
    assert (
        "url(" not in text
        and "@import" not in text
        and "http://" not in text
        and "https://" not in text
    )
    csp = [
        a for t, a in doc.tags if t == "meta" and a.get("http-equiv") == "Content-Security-Policy"
    ]
    assert csp and "default-src 'none'" in (csp[0].get("content") or "")


def test_plots_are_embedded_pngs_of_the_cases_with_series(report: Path) -> None:
    from PIL import Image

    doc = _parse(report.read_text(encoding="utf-8"))
    imgs = [a for t, a in doc.tags if t == "img"]
    assert len(imgs) == 2  # the two engine-start cases have series; the others none
    for a in imgs:
        src = a["src"] or ""
        assert src.startswith("data:image/png;base64,")
        png = base64.b64decode(src.split(",", 1)[1])
        image = Image.open(io.BytesIO(png))
        assert image.format == "PNG" and image.width >= 800 and image.height >= 400
        assert "ECM_Engine.Eng_Speed" in (a["alt"] or "")
        # three units -> three panels with lines in several colours, not a blank canvas
        assert len(image.convert("RGB").getcolors(maxcolors=1 << 20) or []) > 50
    assert "no signals were recorded for this case" in "".join(doc.text)


def test_failed_step_is_shaded_in_the_plot() -> None:
    """A failing step's span is tinted red in the plot; the same case passing has no red there."""
    pytest.importorskip("matplotlib")
    from PIL import Image

    def plot_of(verdict: Verdict) -> Image.Image:
        case = _start_case("c", "40", 1.21, verdict)
        text = report_html(
            [case],
            title="t",
            series={"c": {"ECM_Engine.Eng_Speed": _series(1.21)["ECM_Engine.Eng_Speed"]}},
        )
        src = next(a["src"] for t, a in _parse(text).tags if t == "img")
        assert src is not None
        return Image.open(io.BytesIO(base64.b64decode(src.split(",", 1)[1]))).convert("RGB")

    def reddish(img: Image.Image) -> int:
        return sum(
            n for n, (r, g, b) in _colours(img) if r > 240 and 200 < g < 235 and 200 < b < 235
        )

    assert reddish(plot_of(Verdict.FAIL)) > 5000
    assert reddish(plot_of(Verdict.PASS)) < 100


def test_without_matplotlib_the_report_says_so_and_has_no_images(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    path = write_report(CASES, tmp_path / "r.html", title="no plots", series=SERIES)
    text = path.read_text(encoding="utf-8")
    doc = _parse(text)
    assert not [t for t, _ in doc.tags if t == "img"]
    assert "matplotlib is not installed" in text and "pip install" in text
    assert len(doc.rows["summary"]) == 1 + len(CASES)  # the rest of the report is all there


def test_odd_characters_are_escaped_and_the_file_is_utf8(tmp_path: Path) -> None:
    odd = "a<b>&\"c'\x00\x1b\ud800é€"
    case = CaseRecord(
        odd,
        odd,
        {odd: odd},
        (odd,),
        Verdict.FAIL,
        0,
        S,
        (StepRecord(odd, 0, odd, "log", Verdict.FAIL, 0, S, message=odd),),
        (MeasurementRecord(odd, float("nan"), odd, odd, Verdict.FAIL, 0, S, 0, odd),),
        error=odd,
    )
    path = write_report([case], tmp_path / "odd.html", title=odd)
    raw = path.read_bytes()
    text = raw.decode("utf-8")  # valid UTF-8 although the text held a lone surrogate
    assert "a<b>" not in text and "\x00" not in text and "\x1b" not in text
    assert "a&lt;b&gt;&amp;&quot;c&#x27;\\x00\\x1b\\ud800é€" in text
    doc = _parse(text)
    meas = doc.rows["measurements"][1]
    assert meas[2] == "—"  # NaN: not measured
    assert meas[0] == "a<b>&\"c'\\x00\\x1b\\ud800é€"


def test_unwritable_path_is_one_line_report_error(tmp_path: Path) -> None:
    with pytest.raises(ReportError) as info:
        write_report(CASES, tmp_path / "missing" / "r.html", title="t")
    assert isinstance(info.value, RigError)
    message = str(info.value)
    assert (
        "\n" not in message
        and "missing/r.html" in message
        and message.startswith("cannot write HTML report")
    )
    assert not list(tmp_path.iterdir())


def test_series_lengths_must_match() -> None:
    with pytest.raises(ValueError, match="3 times but 2 values"):
        SeriesData([0.0, 1.0, 2.0], [1.0, 2.0], "V")


def test_verdict_colours_are_distinct() -> None:
    assert len(set(VERDICT_COLOURS.values())) == len(Verdict)


def _colours(img: Any) -> list[tuple[int, tuple[int, int, int]]]:
    """Every RGB colour of a PIL image with its pixel count."""
    out = []
    for n, px in img.getcolors(maxcolors=1 << 24) or []:
        assert isinstance(px, tuple)
        out.append((n, (px[0], px[1], px[2])))
    return out


# ---------------------------------------------------------------------- headless Chromium
def _count_near(img: Any, colour: str, tol: int = 24) -> int:
    want = tuple(int(colour[i : i + 2], 16) for i in (1, 3, 5))
    return sum(
        n
        for n, px in _colours(img)
        if all(abs(a - b) <= tol for a, b in zip(px, want, strict=True))
    )


@pytest.mark.skipif(
    shutil.which(CHROMIUM) is None,
    reason=f"{CHROMIUM} is not installed (Debian: apt-get install chromium)",
)
def test_chromium_renders_the_verdict_table(report: Path, tmp_path: Path) -> None:
    from PIL import Image

    shot = tmp_path / "shot.png"
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--hide-scrollbars",
        "--window-size=1280,1600",
        f"--screenshot={shot}",
        report.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert shot.stat().st_size > 20_000
    img = Image.open(shot).convert("RGB")
    assert img.size == (1280, 1600)
    # not blank: the verdict badges are drawn in their colours (pass, fail, error, skipped)
    for verdict in (Verdict.PASS, Verdict.FAIL, Verdict.ERROR, Verdict.SKIPPED):
        assert _count_near(img, VERDICT_COLOURS[verdict]) > 300, verdict
    # and mostly white page with dark text
    assert _count_near(img, "#ffffff", 4) > img.width * img.height // 3
    assert _count_near(img, "#1f2328", 40) > 2000
