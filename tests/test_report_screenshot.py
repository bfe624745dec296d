"""benchmarks/report_screenshot.py: a report as headless Chromium shows it (skipped where no
Chromium is installed)."""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_report import fabricate_run

from cosil.analysis import report

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "report_screenshot.py"


def _script():  # noqa: ANN202 - a module loaded from a file
    spec = importlib.util.spec_from_file_location("report_screenshot", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cut_drops_the_blank_bottom_and_keeps_every_row(tmp_path: Path) -> None:
    image = np.full((2500, 40, 3), 255, np.uint8)
    image[:1800:7] = 0  # ink down to row 1799, then blank
    png = tmp_path / "page.png"
    Image.fromarray(image).save(png)
    parts = _script().trim_and_cut(png, 1000)
    assert [p.name for p in parts] == ["page-01.png", "page-02.png"]
    rows = [np.asarray(Image.open(p)) for p in parts]
    assert [r.shape[0] for r in rows] == [1000, 819]  # up to the last ink (row 1799), 20 more
    np.testing.assert_array_equal(np.concatenate(rows)[:1800], image[:1800])


@pytest.mark.skipif(not any(map(shutil.which, ("chromium", "chromium-browser"))),
                    reason="no Chromium here")  # fmt: skip
def test_a_report_page_is_screenshot_in_chromium(tmp_path: Path) -> None:
    run = fabricate_run(tmp_path / "run", "cosil", 0, 3)
    report.build_report([run], tmp_path / "report", strips=False, videos=False,
                        bootstrap_reps=100)  # fmt: skip
    assert _script().main([str(tmp_path / "shots"), "--report", str(tmp_path / "report")]) == 0
    page = np.asarray(Image.open(tmp_path / "shots" / "page.png").convert("L"))
    assert page.shape[1] == 1280 and 1000 < page.shape[0] < 16000  # the page, trimmed
    assert (page < 128).mean() > 0.005  # text and figures were drawn, not a blank window
    assert (tmp_path / "shots" / "page-01.png").is_file()
