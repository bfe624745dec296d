"""``surrogate_rank_corr``: the design search's surrogate checked against the scores, per
method, from designs.jsonl's ``surrogate`` records (older runs without the keys still report)."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from markupsafe import escape
from test_analysis_stats import make_run
from test_report import ROBOT, fabricate_run

from cosil.analysis import report, surrogate_rank
from cosil.analysis.results import RunData

REPS = 100


def with_corr(run: RunData, values: list[float | None]) -> RunData:
    """``run`` whose optimised designs logged ``values`` (None: null) over 1, 2, ... designs."""
    designs, k = [], 0
    for d in run.designs:
        if d.phase != "bootstrap":
            k += 1
            logged = {"surrogate_rank_n": float(k + 1), "rl_term": 1.0}
            if values[k - 1] is not None:
                logged["surrogate_rank_corr"] = values[k - 1]
            d = dataclasses.replace(d, surrogate=logged)
        designs.append(d)
    return dataclasses.replace(run, designs=tuple(designs))


def _run(seed: int, n: int, method: str = "cosil") -> RunData:
    designs = [("bootstrap", (0.5,), [1.0])] + [("optimised", (0.1 * i,), [2.0]) for i in range(n)]
    return make_run(designs, method=method, seed=seed)


def test_rank_correlation_per_seed_and_its_mean_by_hand() -> None:
    a = with_corr(_run(0, 4), [None, 0.5, -0.5, 1.0])
    b = with_corr(_run(1, 3), [None, None, 0.1])
    old = _run(2, 4)  # a run older than the keys
    out = surrogate_rank.rank_correlation({"cosil": [a, b, old], "coadapt": [_run(0, 4)]})
    assert list(out["methods"]) == ["cosil"]  # coadapt's runs logged nothing
    e = out["methods"]["cosil"]
    assert e["seeds"] == [0, 1]  # the old run left out
    assert e["per_seed"] == [[None, 0.5, -0.5, 1.0], [None, None, 0.1]]
    assert e["designs_counted"] == [[2, 3, 4, 5], [2, 3, 4]]
    assert e["mean"][0] is None and e["mean"][1] == 0.5
    assert e["mean"][2] == pytest.approx((-0.5 + 0.1) / 2) and e["mean"][3] == 1.0
    assert e["run_means"] == [pytest.approx(1.0 / 3), pytest.approx(0.1)]
    assert e["mean_over_seeds"] == pytest.approx((1.0 / 3 + 0.1) / 2)
    assert "no better than chance" in out["meaning"]


def add_corr(run: Path, values: list[float | None]) -> None:
    records = [json.loads(line) for line in (run / "designs.jsonl").read_text().splitlines()]
    k = 0
    for r in records:
        if r["phase"] != "bootstrap":
            r["surrogate"] = {"rl_term": 2.0, "il_term": 0.5, "surrogate_rank_n": k + 1,
                              "surrogate_rank_corr": values[k]}  # fmt: skip
            k += 1
    (run / "designs.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))


def test_report_plots_and_tables_it_and_old_runs_still_report(tmp_path: Path) -> None:
    root = tmp_path / "sweep"
    values = {0: [None, None, 0.6, 0.2], 1: [None, None, -0.2, 0.4]}
    for seed in (0, 1):
        add_corr(fabricate_run(root / f"cosil-s{seed}", "cosil", seed, 5), values[seed])
        fabricate_run(root / f"coadapt-s{seed}", "coadapt", seed, 5)  # old: no keys
    rep = report.build_report([root], tmp_path / "out", strips=False, videos=False,
                              bootstrap_reps=REPS)  # fmt: skip
    task = rep.data["tasks"][ROBOT]
    e = task["surrogate_rank"]["methods"]["cosil"]
    assert list(task["surrogate_rank"]["methods"]) == ["cosil"]
    assert e["mean"][:2] == [None, None]
    np.testing.assert_allclose(e["mean"][2:], [0.2, 0.3])
    assert (tmp_path / "out" / f"{ROBOT}-surrogate-rank.png").is_file()
    assert task["figures"]["surrogate-rank"]["methods"]["cosil"]["seeds"] == [0, 1]
    page = rep.index.read_text()
    assert str(escape(surrogate_rank.MEANING)) in page
    assert f"{ROBOT}-surrogate-rank.png" in re.findall(r"src='([^']+)'", page)
    assert "+0.60 (3)" in page  # the design table: the value and the designs it rests on
    assert not rep.notes, rep.notes
    # only old runs: no section, no figure and no note about it
    old = report.build_report([root / "coadapt-s0", root / "coadapt-s1"], tmp_path / "old",
                              strips=False, videos=False, bootstrap_reps=REPS)  # fmt: skip
    assert old.data["tasks"][ROBOT]["surrogate_rank"]["methods"] == {}
    assert not (tmp_path / "old" / f"{ROBOT}-surrogate-rank.png").exists()
    assert str(escape(surrogate_rank.MEANING)) not in old.index.read_text() and not old.notes
