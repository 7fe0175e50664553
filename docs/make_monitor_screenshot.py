"""docs/monitor.png from a terminal screen of ``rig monitor``: ANSI text -> Rich SVG -> PNG (headless chromium).

    python docs/make_monitor_screenshot.py SCREEN.ansi [-o docs/monitor.png]

SCREEN.ansi is what ``tmux capture-pane -e -p`` printed. tests/test_monitor_tmux.py writes the
screenshot itself when run with ``RIG_SCREENSHOT=docs/monitor.png`` (the screen at the moment the
timeout shows red).
"""

from __future__ import annotations

import argparse
import io
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from rich.console import Console
from rich.text import Text

WIDTH = 160


def ansi_to_svg(ansi: str, *, width: int = WIDTH, title: str = "rig monitor") -> str:
    """The screen as an SVG of a terminal window (Rich's ``export_svg``)."""
    console = Console(record=True, width=width, file=io.StringIO(), force_terminal=True, color_system="truecolor")
    for line in ansi.rstrip("\n").split("\n"):
        console.print(Text.from_ansi(line), no_wrap=True, overflow="crop", crop=True)
    return console.export_svg(title=title)


def svg_to_png(svg: str, out: Path, *, chromium: str | None = None) -> Path:
    """A PNG of the SVG, by headless chromium (window as large as the SVG's viewBox)."""
    browser = chromium or shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if browser is None:
        raise SystemExit("make_monitor_screenshot: needs chromium (headless) on PATH")
    head = svg[: svg.index(">")]
    view = head.split('viewBox="', 1)[1].split('"', 1)[0].split()
    w, h = (int(float(v)) + 1 for v in view[2:4])
    with tempfile.TemporaryDirectory(prefix="rig-shot-") as tmp:
        page = Path(tmp) / "screen.html"
        page.write_text(f'<html><body style="margin:0;background:#0c0c0c">{svg}</body></html>', encoding="utf-8")
        shot = Path(tmp) / "shot.png"
        subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                        f"--window-size={w},{h}", f"--screenshot={shot}", page.as_uri()],
                       check=True, capture_output=True, timeout=120)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(shot, out)
    return out


def ansi_to_png(ansi: str, out: Path) -> Path:
    """ANSI screen text -> PNG at ``out``."""
    return svg_to_png(ansi_to_svg(ansi), out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("screen", type=Path, help="ANSI text of the screen (tmux capture-pane -e -p)")
    p.add_argument("-o", "--output", type=Path, default=Path(__file__).with_name("monitor.png"))
    args = p.parse_args(argv)
    print(ansi_to_png(args.screen.read_text(encoding="utf-8"), args.output))
    return 0


if __name__ == "__main__":
    sys.exit(main())
