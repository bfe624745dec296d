"""Screenshots of a ``cosil report`` page as a reader sees it, in headless Chromium.

``python benchmarks/report_screenshot.py OUT DIR [DIR ...]`` builds the report of the run (or
sweep) directories ``DIR`` into ``OUT/report`` (no videos, so it stays quick) and writes
``OUT/page.png``, the whole page at ``--width`` CSS pixels, and ``OUT/page-NN.png``, the same cut
into screens of ``--screen`` pixels, small enough to look at one by one. ``--report DIR``
screenshots a report already built instead. Chromium runs headless with a fresh profile and no
network services (Debian: ``apt-get install chromium``); nothing outside ``OUT`` is written.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if found := shutil.which(name):
            return found
    raise SystemExit("no Chromium found: apt-get install -y chromium")


def screenshot(index: Path, png: Path, width: int, height: int) -> None:
    """``index`` rendered in a ``width`` x ``height`` window into ``png``."""
    with tempfile.TemporaryDirectory(prefix="cosil-chromium-") as profile:
        cmd = [
            chromium(), *_FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}",
            f"--screenshot={png}", index.resolve().as_uri(),
        ]  # fmt: skip
        subprocess.run(cmd, check=True, capture_output=True, timeout=180)


def trim_and_cut(png: Path, screen: int) -> list[Path]:
    """Cut the blank bottom of ``png`` off and cut the rest into screens of ``screen`` rows."""
    image = np.asarray(Image.open(png).convert("RGB"))
    inked = np.flatnonzero((image < 250).any(axis=(1, 2)))
    image = image[: int(inked[-1]) + 20] if inked.size else image
    Image.fromarray(image).save(png)
    parts = []
    for k, top in enumerate(range(0, image.shape[0], screen), 1):
        part = png.with_name(f"{png.stem}-{k:02d}.png")
        Image.fromarray(image[top : top + screen]).save(part)
        parts.append(part)
    return parts


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", type=Path, help="folder for the report and the screenshots")
    p.add_argument("dirs", nargs="*", help="run or sweep directories to report")
    p.add_argument("--report", type=Path, help="an index.html's folder to screenshot instead")
    p.add_argument("--width", type=int, default=1280, help="window width (default 1280)")
    p.add_argument("--height", type=int, default=16000, help="window height (default 16000)")
    p.add_argument("--screen", type=int, default=1000, help="rows per cut (default 1000)")
    p.add_argument("--no-render", action="store_true", help="no design strips")
    args = p.parse_args(argv)
    if bool(args.dirs) == bool(args.report):
        p.error("give run directories or --report, not both")
    args.out.mkdir(parents=True, exist_ok=True)
    folder = args.report
    if folder is None:
        from cosil.analysis.report import build_report

        folder = args.out / "report"
        built = build_report(
            args.dirs, folder, videos=False, strips=not args.no_render, bootstrap_reps=500
        )
        for note in built.notes:
            print(f"note: {note}", file=sys.stderr)
    page = args.out / "page.png"
    screenshot(folder / "index.html", page, args.width, args.height)
    parts = trim_and_cut(page, args.screen)
    print(f"{page} and {len(parts)} screens: {parts[0].name} .. {parts[-1].name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
