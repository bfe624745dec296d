"""``cosil report``'s statistics and diagnostics sections on fabricated run directories."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_report import EPISODES_PER_DESIGN, ROBOT, fabricate_run

from cosil.analysis import interval_plots, report, results

SEEDS = (0, 1, 2)
N_DESIGNS = 3
REPS = 200


def write_diagnostics(run: Path, q_rl: float, torn: bool = False) -> None:
    """One row per episode: Q_RL = q_rl + episode, Q_IL missing in episode 0, two unknown
    columns (numbers, text), and (``torn``) a half-written last line."""
    n = N_DESIGNS * EPISODES_PER_DESIGN
    lines = ["design_id,episode,online_q_rl,online_q_il,demo_return_min,demo_return_mean,"
             "demo_return_max,online_alpha,future_number,future_text"]  # fmt: skip
    for e in range(n):
        q_il = "" if e == 0 else f"{2.0 * e}"
        lines.append(f"{e // EPISODES_PER_DESIGN},{e},{q_rl + e},{q_il},1,{e},{10 + e},0.2,{e},x")
    text = "\n".join(lines) + "\n" + ("0,99,1e9" if torn else "")
    (run / "diagnostics.csv").write_text(text)


def add_surrogate(run: Path) -> None:
    records = [json.loads(line) for line in (run / "designs.jsonl").read_text().splitlines()]
    for r in records:
        if r["phase"] != "bootstrap":
            r["surrogate"] = {"omega_opt": 0.1, "rl_term": 9.0, "il_term": 1.5,
                              "rl_term_swarm_std": 0.3, "il_term_swarm_std": 0.2}  # fmt: skip
    (run / "designs.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("stats-sweep")
    for method in ("cosil", "coadapt"):
        for seed in SEEDS:
            run = fabricate_run(root / f"{method}-s{seed}", method, seed, N_DESIGNS)
            if method == "cosil":  # coadapt runs are old: no diagnostics, expert, surrogate
                write_diagnostics(run, q_rl=100.0 * seed, torn=seed == 0)
                add_surrogate(run)
                expert = {"design": [1.0] * 6, "training_returns": [5.0, 7.5],
                          "demo_returns": [10.0, 20.0, 30.0]}  # fmt: skip
                (run / "expert.json").write_text(json.dumps(expert))
    return root


@pytest.fixture(scope="module")
def built(sweep: Path, tmp_path_factory: pytest.TempPathFactory) -> report.Report:
    out = tmp_path_factory.mktemp("stats-report")
    return report.build_report([sweep], out, strips=False, videos=False, bootstrap_reps=REPS)


def test_statistics_figures_are_written_as_png_and_svg_and_linked(built: report.Report) -> None:
    page = built.index.read_text()
    refs = set(re.findall(r"(?:src|href)='([^'#]+)'", page))
    for kind in ("intervals", "design-drop", "diagnostics"):
        png, svg = built.out / f"{ROBOT}-{kind}.png", built.out / f"{ROBOT}-{kind}.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", kind
        assert b"<svg" in svg.read_bytes()[:1000], kind
        assert {png.name, svg.name} <= refs and png in built.files and svg in built.files
    assert not built.notes, built.notes


def test_the_same_data_gives_the_same_svg(
    sweep: Path, built: report.Report, tmp_path: Path
) -> None:
    """No date and fixed ids: a rebuilt report's figures differ only where the data does. One
    rebuild, with one run's Q_RL moved: the diagnostics figure changes, the others are the
    same bytes."""
    changed = tmp_path / "changed"
    shutil.copytree(sweep, changed)
    write_diagnostics(changed / "cosil-s1", q_rl=250.0)
    other = report.build_report(
        [changed], tmp_path / "other", strips=False, videos=False, bootstrap_reps=REPS
    )
    svg = lambda rep, kind: (rep.out / f"{ROBOT}-{kind}.svg").read_bytes()  # noqa: E731
    assert svg(other, "diagnostics") != svg(built, "diagnostics")
    for kind in ("intervals", "design-drop"):
        assert svg(other, kind) == svg(built, kind), kind
    # and the diagnostics figure drawn again from the same runs is the same bytes
    runs: dict[str, list[results.RunData]] = {}
    for path in sorted(p for p in sweep.iterdir() if p.name.startswith("cosil")):
        runs.setdefault("cosil", []).append(results.load_run(path))
    for name in ("a.png", "b.png"):
        interval_plots.plot_diagnostics(ROBOT, runs, tmp_path / name)
    assert (tmp_path / "a.svg").read_bytes() == (tmp_path / "b.svg").read_bytes()


def test_report_json_holds_intervals_drop_and_exploration(built: report.Report) -> None:
    data = json.loads((built.out / "report.json").read_text())
    task = data["tasks"][ROBOT]
    iv = task["score_intervals"]
    assert iv["reps"] == REPS and iv["baseline"] == "coadapt"
    for method in ("cosil", "coadapt"):
        entry = iv["methods"][method]
        assert entry["seeds"] == list(SEEDS)
        best = sorted(entry["best_per_run"])
        assert entry["best_iqm"]["value"] == pytest.approx(np.mean(best))  # n=3: trims 0
        assert entry["best_iqm"]["low"] <= entry["best_iqm"]["value"] <= entry["best_iqm"]["high"]
    # P(X > Y) over every (CoSIL run, Co-Adaptation run) pair, ties half (Mann-Whitney)
    x, y = (iv["methods"][m]["best_per_run"] for m in ("cosil", "coadapt"))
    wins = [float(a > b) + 0.5 * float(a == b) for a in x for b in y]
    assert iv["improvement"]["cosil"]["best"]["value"] == pytest.approx(np.mean(wins))
    drop = task["design_drop"]["methods"]["cosil"]
    assert task["design_drop"]["k"] == 5
    assert all(p["k"] == EPISODES_PER_DESIGN for p in drop["per_run"])
    assert drop["n_changes"] == len(SEEDS) * (N_DESIGNS - 1)  # design 0 is the bootstrap one
    ex = task["exploration"]["methods"]["cosil"]
    assert ex["distinct"]["mean"] == N_DESIGNS - 1 and ex["distinct_all"]["mean"] == N_DESIGNS
    assert len(ex["param_std"]) == 6
    page = built.index.read_text()
    for heading in ("interquartile mean", "Return at a design change", "Design exploration"):
        assert heading in page, heading


def test_diagnostics_series_skip_the_torn_row_and_average_across_seeds(
    built: report.Report, sweep: Path
) -> None:
    run = results.load_run(sweep / "cosil-s0")
    assert run.diagnostics is not None and "future_number" in run.diagnostics
    assert "future_text" not in run.diagnostics  # unknown and not numbers: ignored, no note
    assert run.diagnostics["episode"].tolist() == list(range(N_DESIGNS * EPISODES_PER_DESIGN))
    assert np.isnan(run.diagnostics["online_q_il"][0])
    fig = built.data["tasks"][ROBOT]["figures"]["diagnostics"]
    assert list(fig["methods"]) == ["cosil"]  # coadapt runs have no diagnostics.csv
    cols = fig["methods"]["cosil"]["columns"]
    n = N_DESIGNS * EPISODES_PER_DESIGN
    np.testing.assert_allclose(cols["online_q_rl"]["mean"], 100.0 + np.arange(n))  # seeds 0-2
    assert cols["online_q_il"]["mean"][0] is None and cols["online_q_il"]["mean"][1] == 2.0
    assert cols["demo_return_max"]["mean"][3] == 13.0
    assert "il_return" in cols and "online_entropy" not in cols  # not logged: no panel


def test_runs_table_shows_the_expert_and_the_surrogate_terms(built: report.Report) -> None:
    rows = {(r["method"], r["seed"]): r for r in built.data["tasks"][ROBOT]["runs"]}
    cosil, coadapt = rows[("cosil", 0)], rows[("coadapt", 0)]
    assert cosil["expert_demo_return_mean"] == 20.0
    assert cosil["expert_last_training_return"] == 7.5
    assert coadapt["expert_demo_return_mean"] is None and not coadapt["diagnostics"]
    assert cosil["design_rows"][1]["surrogate"]["il_term"] == 1.5
    assert cosil["design_rows"][0]["surrogate"] is None
    page = built.index.read_text()
    assert "&omega; Q_IL" in page and "20.0" in page


def test_runs_without_diagnostics_and_one_seed_still_report(tmp_path: Path) -> None:
    run = fabricate_run(tmp_path / "runs" / "cosil-s0", "cosil", 0, N_DESIGNS)
    rep = report.build_report(
        [run], tmp_path / "out", strips=False, videos=False, bootstrap_reps=REPS, drop_episodes=2
    )
    task = rep.data["tasks"][ROBOT]
    assert "diagnostics" not in task["figures"]
    assert not (tmp_path / "out" / f"{ROBOT}-diagnostics.png").exists()
    iqm = task["score_intervals"]["methods"]["cosil"]["best_iqm"]
    assert iqm["low"] is None and iqm["n"] == 1
    assert task["design_drop"]["methods"]["cosil"]["per_run"][0]["k"] == 2
    assert "[n/a]" in rep.index.read_text()
    with pytest.raises(ValueError, match="bootstrap_reps"):
        report.build_report([run], tmp_path / "o2", bootstrap_reps=0)


def test_no_bootstrap_leaves_the_bootstrap_out_of_the_best_design_table_too(tmp_path) -> None:
    """One rule for the page: a bootstrap design that scores best counts only when included."""
    runs = [fabricate_run(tmp_path / "s" / f"c{seed}", "cosil", seed, 3) for seed in (0, 1)]
    for run in runs:  # design 0 (the bootstrap) now scores far above the optimised ones
        lines = (run / "metrics.csv").read_text().splitlines()
        rows = [line.split(",") for line in lines[1:]]
        for row in rows:
            row[2] = str(float(row[2]) + 1000.0) if row[0] == "0" else row[2]
        (run / "metrics.csv").write_text("\n".join([lines[0], *map(",".join, rows)]) + "\n")
    both = {}
    for include in (True, False):
        rep = report.build_report(
            [tmp_path / "s"], tmp_path / f"r{include}", strips=False, videos=False,
            bootstrap_reps=REPS, include_bootstrap=include,
        )  # fmt: skip
        (row,) = rep.data["tasks"][ROBOT]["table"]
        both[include] = row
        said = "left out of every score" if not include else "count as designs everywhere"
        assert (
            said in rep.index.read_text() and "best 20% of episode returns" in rep.index.read_text()
        )
    assert both[True]["design_id"] == 0 and both[True]["best_score"] > 900
    assert both[False]["design_id"] > 0 and both[False]["best_per_seed_mean"] < 900
