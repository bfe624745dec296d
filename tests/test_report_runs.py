"""A report from two real smoke runs of two methods (the loop's actual output)."""

from __future__ import annotations

import csv
import re

import numpy as np

from cosil.analysis.report import build_report
from cosil.coadapt.presets import make_config
from cosil.coadapt.score import design_score
from cosil.runs.session import train


def test_report_from_two_smoke_runs(tmp_path):
    runs = []
    for method in ("cosil", "coadapt"):
        config = make_config("halfcheetah", method, "smoke", cache_dir=str(tmp_path / "cache"))
        runs.append(train(config, tmp_path / method, interactive=False).run_dir.path)
    report = build_report(runs, tmp_path / "report", video_steps=20)
    html = report.index.read_text()
    images = [f for f in re.findall(r"(?:src|href)=['\"]([^'\"#]+)['\"]", html) if f]
    assert images
    for name in images:
        assert (tmp_path / "report" / name).exists(), name
    for kind in ("sorted", "order", "design-params", "returns", "strip", "best"):
        assert any(kind in name for name in images), kind
    assert not report.notes, report.notes  # every figure, strip and video could be made

    sorted_fig = report.data["tasks"]["halfcheetah"]["figures"]["sorted"]
    for method, run_dir in zip(("cosil", "coadapt"), runs, strict=True):
        with open(run_dir / "metrics.csv") as f:
            rows = list(csv.DictReader(f))
        by_design: dict[int, list[float]] = {}
        for row in rows:
            by_design.setdefault(int(row["design_id"]), []).append(float(row["env_return"]))
        expected = sorted(design_score(r) for r in by_design.values())
        np.testing.assert_allclose(sorted_fig["methods"][method]["mean"], expected)
