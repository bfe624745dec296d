"""Paired statistics across seeds: pairing by shared bootstrap, per-seed differences, the
paired probability of improvement and the per-design difference, on crafted runs whose answers
are known by hand, and their place in ``cosil report``."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from test_analysis_stats import make_run
from test_report import ROBOT, fabricate_run

from cosil.analysis import intervals, paired, report
from cosil.analysis.results import RunData
from cosil.cli import main

REPS = 500
BOOT = [("bootstrap", (0.1, 0.2), [100.0, 90.0]), ("bootstrap", (0.3, 0.4), [200.0, 150.0])]


def run_with(
    method: str, seed: int, optimised: list[tuple[tuple[float, ...], float]], **kw: object
) -> RunData:
    """A run with the shared ``BOOT`` designs (unless ``boot`` is given), then ``optimised``
    (design, score) designs; ``make_run`` scores a design by its highest return."""
    boot = kw.pop("boot", BOOT)
    designs = boot + [("optimised", d, [score, score - 50.0]) for d, score in optimised]
    run = make_run(designs, method=method, seed=seed)
    config = run.config | {"bootstrap_designs": len(boot), "designs": len(optimised), **kw}
    return dataclasses.replace(run, config=config)


def test_pairs_share_a_bootstrap_and_give_differences_by_hand() -> None:
    # (best, final) per seed: cosil (300, 250), (240, 240), (500, 400); coadapt (260, 260) etc.
    cosil = [
        run_with("cosil", 0, [((0.5, 0.5), 300.0), ((0.6, 0.6), 250.0)]),
        run_with("cosil", 1, [((0.5, 0.5), 240.0), ((0.6, 0.6), 240.0)]),
        run_with("cosil", 2, [((0.5, 0.5), 500.0), ((0.6, 0.6), 400.0)]),
    ]
    coadapt = [
        run_with("coadapt", 0, [((0.7, 0.1), 260.0), ((0.8, 0.1), 260.0)]),
        run_with("coadapt", 1, [((0.7, 0.1), 240.0), ((0.8, 0.1), 230.0)]),
        run_with("coadapt", 2, [((0.7, 0.1), 250.0), ((0.8, 0.1), 450.0)]),
    ]
    data = paired.paired_differences({"cosil": cosil, "coadapt": coadapt}, reps=REPS)
    comp = data["comparisons"]["cosil"]
    assert data["reference"] == "coadapt" and list(data["comparisons"]) == ["cosil"]
    assert comp["n"] == comp["n_shared_bootstrap"] == 3 and comp["notes"] == []
    assert [p["best_difference"] for p in comp["pairs"]] == [40.0, 0.0, 50.0]
    assert [p["final_difference"] for p in comp["pairs"]] == [-10.0, 10.0, -50.0]
    best, final = comp["best"], comp["final"]
    assert best["mean_difference"]["value"] == pytest.approx(30.0)
    assert best["mean_difference"]["n"] == 3
    assert 0.0 <= best["mean_difference"]["low"] < 30.0 < best["mean_difference"]["high"] <= 50.0
    assert best["probability_of_improvement"]["value"] == pytest.approx(2.5 / 3)  # a tie: half
    assert final["probability_of_improvement"]["value"] == pytest.approx(1 / 3)
    poi = final["probability_of_improvement"]
    assert 0.0 <= poi["low"] <= poi["value"] <= poi["high"] <= 1.0
    assert comp["per_design"]["n"] == 0  # the methods chose their own designs
    # the typical design beside the luckiest: the mean over the optimised designs
    assert [p["mean"] for p in comp["pairs"]] == [275.0, 240.0, 450.0]
    assert [p["mean_reference"] for p in comp["pairs"]] == [260.0, 235.0, 350.0]
    assert [p["mean_difference"] for p in comp["pairs"]] == [15.0, 5.0, 100.0]
    assert comp["mean"]["mean_difference"]["value"] == pytest.approx(40.0)
    assert comp["mean"]["probability_of_improvement"]["value"] == 1.0


def test_other_bootstrap_pairs_on_seed_and_budget_with_a_note_or_not_at_all() -> None:
    other = [("bootstrap", (0.9, 0.9), [10.0, 5.0])] * 2
    cosil = [
        run_with("cosil", 0, [((0.5, 0.5), 300.0)], boot=other),
        run_with("cosil", 1, [((0.5, 0.5), 300.0), ((0.5, 0.6), 1.0)], boot=other),
        run_with("cosil", 2, [((0.5, 0.5), 300.0)]),
    ]
    coadapt = [run_with("coadapt", s, [((0.7, 0.1), 100.0)]) for s in (0, 1, 2, 3)]
    pairs, notes = paired.pair_runs(cosil, coadapt)
    assert [(p.seed, p.shared_bootstrap) for p in pairs] == [(0, False), (2, True)]
    assert any("[0]" in n and "seed, robot and budget only" in n for n in notes), notes
    assert any("[1]" in n and "not paired" in n for n in notes), notes  # other budget too


def test_fewer_than_two_pairs_are_listed_but_not_estimated() -> None:
    runs = {
        "cosil": [run_with("cosil", 0, [((0.5, 0.5), 300.0)])],
        "coadapt": [run_with("coadapt", 0, [((0.7, 0.1), 100.0)])],
    }
    comp = paired.paired_differences(runs, reps=REPS)["comparisons"]["cosil"]
    # the best counts the shared bootstrap: Coadapt's best is its bootstrap design's 200
    assert comp["n"] == 1 and comp["pairs"][0]["best_difference"] == 100.0
    assert comp["best"] is None and comp["final"] is None
    assert any("fewer than 2" in n for n in comp["notes"])
    alone = paired.paired_differences({"cosil": runs["cosil"]}, reps=REPS)
    assert alone["comparisons"] == {} and "no run of the reference" in alone["notes"][0]


def test_any_method_can_be_the_reference() -> None:
    runs = {
        m: [run_with(m, s, [((0.5, 0.5), base + 10.0 * s)]) for s in (0, 1)]
        for m, base in (("cosil", 500.0), ("coadapt", 400.0), ("coil", 300.0))
    }
    data = paired.paired_differences(runs, reference="coil", reps=REPS)
    assert list(data["comparisons"]) == ["cosil", "coadapt"]
    assert data["comparisons"]["coadapt"]["best"]["mean_difference"]["value"] == 100.0


def test_per_design_difference_for_replayed_designs_resamples_seeds() -> None:
    # Seeds 0 and 1 replay the same 3 designs: differences +10 each (seed 0), +30 (seed 1).
    # Seed 2 chose its own designs and is left out of the per-design difference.
    seq = [(0.5, 0.5), (0.6, 0.4), (0.2, 0.9)]
    cosil, coadapt = [], []
    for seed, gain in ((0, 10.0), (1, 30.0)):
        coadapt.append(run_with("coadapt", seed, [(d, 200.0 + i) for i, d in enumerate(seq)]))
        replay = [(tuple(x + 1e-12 for x in d), 200.0 + i + gain) for i, d in enumerate(seq)]
        cosil.append(run_with("cosil", seed, replay))
    coadapt.append(run_with("coadapt", 2, [(d, 200.0) for d in seq]))
    cosil.append(run_with("cosil", 2, [((0.1, 0.1), 900.0)] * 3))
    comp = paired.paired_differences({"cosil": cosil, "coadapt": coadapt}, reps=2000)
    pd = comp["comparisons"]["cosil"]["per_design"]
    assert pd["n"] == 2 and [s["seed"] for s in pd["per_seed"]] == [0, 1]
    assert [row["difference"] for row in pd["by_index"]] == [[10.0, 30.0]] * 3
    assert pd["mean"]["value"] == pytest.approx(20.0)
    assert pd["mean"]["n"] == 6 and pd["mean"]["n_clusters"] == 2
    # Resampling seeds, both resamples of one seed (25% each) reach the ends exactly;
    # resampling the 6 designs independently would put the 2.5% point near 13.
    assert pd["mean"]["low"] == pytest.approx(10.0) and pd["mean"]["high"] == pytest.approx(30.0)


def test_clustered_mean_without_two_clusters_has_no_interval() -> None:
    assert intervals.clustered_mean([[1.0, 3.0]], reps=REPS) == {
        "value": 2.0, "low": None, "high": None, "n": 2, "n_clusters": 1
    }  # fmt: skip
    assert intervals.clustered_mean([], reps=REPS)["value"] is None


def share_bootstrap(run: Path, source: Path) -> None:
    """Give ``run`` the bootstrap (design 0: its designs.jsonl line and metrics rows) of
    ``source``, as a shared bootstrap would."""
    lines = (run / "designs.jsonl").read_text().splitlines()
    lines[0] = (source / "designs.jsonl").read_text().splitlines()[0]
    (run / "designs.jsonl").write_text("\n".join(lines) + "\n")
    rows = (run / "metrics.csv").read_text().splitlines()
    theirs = (source / "metrics.csv").read_text().splitlines()
    head, boot = theirs[0], [r for r in theirs[1:] if r.split(",")[0] == "0"]
    mine = [r for r in rows[1:] if r.split(",")[0] != "0"]
    assert head == rows[0] and head.startswith("design_id,")
    (run / "metrics.csv").write_text("\n".join([head, *boot, *mine]) + "\n")


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("paired-sweep")
    for seed in (0, 1, 2):
        ref = fabricate_run(root / f"coadapt-s{seed}", "coadapt", seed, 3)
        share_bootstrap(fabricate_run(root / f"cosil-s{seed}", "cosil", seed, 3), ref)
    return root


@pytest.fixture(scope="module")
def built(sweep: Path, tmp_path_factory: pytest.TempPathFactory) -> report.Report:
    out = tmp_path_factory.mktemp("paired-report")
    return report.build_report([sweep], out, strips=False, videos=False, bootstrap_reps=REPS)


def test_report_shows_the_paired_table_figure_and_json(built: report.Report) -> None:
    data = json.loads((built.out / "report.json").read_text())
    comp = data["tasks"][ROBOT]["paired"]["comparisons"]["cosil"]
    assert comp["n"] == comp["n_shared_bootstrap"] == 3 and not comp["notes"]
    diffs = [p["best_difference"] for p in comp["pairs"]]
    assert comp["best"]["mean_difference"]["value"] == pytest.approx(np.mean(diffs))
    png = built.out / f"{ROBOT}-paired.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png in built.files
    page = built.index.read_text()
    assert "Paired by seed: difference to Co-Adaptation" in page
    for kind in ("best", "mean", "final"):  # each pair's three scores, with the reference's
        for p in comp["pairs"]:
            cells = [f"{p[kind]:.1f}", f"{p[kind + '_reference']:.1f}"]
            assert "</td><td>".join([*cells, f"{p[kind + '_difference']:.1f}"]) in page
    assert "<th colspan='2'>mean (optimised)</th>" in page
    refs = set(re.findall(r"(?:src|href)='([^'#]+)'", page))
    assert {png.name, png.with_suffix(".svg").name} <= refs
    assert not built.notes, built.notes


def test_cli_paired_reference_picks_the_method_differences_are_taken_to(
    sweep: Path, built: report.Report, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    argv = ["report", str(sweep), "--out", str(out), "--no-render", "--bootstrap-reps", "100",
            "--paired-reference", "cosil"]  # fmt: skip
    assert main(argv) == 0
    data = json.loads((out / "report.json").read_text())["tasks"][ROBOT]["paired"]
    assert data["reference"] == "cosil" and list(data["comparisons"]) == ["coadapt"]
    flipped = [p["best_difference"] for p in data["comparisons"]["coadapt"]["pairs"]]
    default = built.data["tasks"][ROBOT]["paired"]["comparisons"]["cosil"]["pairs"]
    assert flipped == [-p["best_difference"] for p in default]
