"""A report from a real run (the loop's actual output, policies and all), as small as it goes."""

from __future__ import annotations

import csv
import re

import numpy as np

from cosil.analysis.report import build_report
from cosil.coadapt.presets import make_config
from cosil.coadapt.score import design_score
from cosil.runs.lifecycle import train


def test_report_from_a_smoke_run(tmp_path):
    # Coadapt needs no expert; one optimised design after the bootstrap one still gives a
    # design change, a two-design strip and a policy checkpoint per design for the video.
    config = make_config(
        "halfcheetah",
        "coadapt",
        "smoke",
        cache_dir=str(tmp_path / "cache"),
        designs=1,
        episodes_per_design=2,
    )
    run_dir = train(config, tmp_path / "run", interactive=False).run_dir.path
    report = build_report([run_dir], tmp_path / "report", video_steps=20)
    html = report.index.read_text()
    images = [f for f in re.findall(r"(?:src|href)=['\"]([^'\"#]+)['\"]", html) if f]
    for name in images:
        assert (tmp_path / "report" / name).exists(), name
    for kind in ("sorted", "order", "design-params", "returns", "strip", "best"):
        assert any(kind in name for name in images), kind
    assert not report.notes, report.notes  # every figure, strip and video could be made

    with open(run_dir / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    by_design: dict[int, list[float]] = {}
    for row in rows:
        by_design.setdefault(int(row["design_id"]), []).append(float(row["env_return"]))
    assert len(by_design) == 2
    expected = sorted(design_score(r) for r in by_design.values())
    sorted_fig = report.data["tasks"]["halfcheetah"]["figures"]["sorted"]
    np.testing.assert_allclose(sorted_fig["methods"]["coadapt"]["mean"], expected)
    assert report.data["tasks"]["halfcheetah"]["figures"]["returns"]["design_changes"] == [2]
