"""A report a reader trusts at a glance: what a browser showed wrong, each checked where it is
drawn (text inside the picture, a constant as a flat line, no gaps, whole-number ranks, an
env-steps axis) or written (short runs table, sections left out with a reason, settings,
versions, links, the export command)."""

from __future__ import annotations

import json
import re
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from test_report import EPISODES_PER_DESIGN, ROBOT, fabricate_run

import cosil
from cosil.analysis import interval_plots, plots, report, results

SEEDS = (0, 1)
N_DESIGNS = 4
REPS = 100
ALPHA = 0.2


class Recording(Figure):
    made: list[Figure] = []

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        Recording.made.append(self)


def write_diagnostics(run: Path, seed: int) -> None:
    """Per episode: Q_RL and entropy only in even episodes (an episode too short for an
    update has none), alpha a fixed 0.2 with float32 noise as the loop's means carry it."""
    rng = np.random.default_rng(seed)
    lines = ["design_id,episode,online_q_rl,online_entropy,online_alpha"]
    for e in range(N_DESIGNS * EPISODES_PER_DESIGN):
        q, ent = (f"{10.0 + e}", f"{-e / 10}") if e % 2 == 0 else ("", "")
        alpha = np.float32(ALPHA) + np.float32(rng.normal(0, 3e-7))
        lines.append(f"{e // EPISODES_PER_DESIGN},{e},{q},{ent},{float(alpha)!r}")
    (run / "diagnostics.csv").write_text("\n".join(lines) + "\n")


def adopt_bootstrap(run: Path) -> None:
    """As a run that adopted its bootstrap design from a shared run: it started after it."""
    first = float(json.loads((run / "designs.jsonl").read_text().splitlines()[0])["wall_time"])
    meta = json.loads((run / "meta.json").read_text())
    meta["start_time"] = datetime.fromtimestamp(first + 1.0, UTC).isoformat()
    (run / "meta.json").write_text(json.dumps(meta))


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("glitch-sweep")
    for method, particles in (("cosil", 64), ("coadapt", 32), ("coil", 64)):
        for seed in SEEDS:
            run = fabricate_run(
                root / f"{method}-s{seed}", method, seed, N_DESIGNS, pso_particles=particles,
                share_bootstrap=True,
            )  # fmt: skip
            write_diagnostics(run, seed)
            adopt_bootstrap(run)
            (run / "log.txt").write_text("the run's log\n")
    return root


@pytest.fixture(scope="module")
def drawn(
    sweep: Path, tmp_path_factory: pytest.TempPathFactory
) -> tuple[report.Report, list[Figure]]:
    out = tmp_path_factory.mktemp("glitch-report")
    Recording.made = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "Figure", Recording)
        mp.setattr(interval_plots, "Figure", Recording)
        rep = report.build_report([sweep], out, strips=False, videos=False, bootstrap_reps=REPS)
    return rep, list(Recording.made)


def _titled(figures: list[Figure], words: str) -> Figure:
    [fig] = [
        f
        for f in figures
        if words in " ".join([f.get_suptitle(), *(a.get_title() for a in f.axes)])
    ]
    return fig


def _outside(fig: Figure) -> list[str]:
    """What of ``fig`` is drawn beyond its edges (titles, labels, tick labels, legends)."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    edge = fig.bbox
    out = []
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        box = ax.get_tightbbox(renderer)
        if (
            box.x0 < edge.x0 - 1
            or box.x1 > edge.x1 + 1
            or box.y0 < edge.y0 - 1
            or box.y1 > edge.y1 + 1
        ):
            out.append(f"axes {ax.get_title()!r}: {box} beyond {edge}")
    return out


# ----------------------------------------------------------------------------- the figures
def test_no_figure_draws_text_beyond_its_edges(drawn: tuple[report.Report, list]) -> None:
    rep, figures = drawn
    kinds = set(rep.data["tasks"][ROBOT]["figures"])
    assert {"sorted", "order", "returns", "intervals", "paired", "diagnostics"} <= kinds
    assert len(figures) >= 7
    for fig in figures:
        assert not _outside(fig), fig.get_suptitle()


def test_the_intervals_figure_names_the_baseline_inside_the_picture(
    drawn: tuple[report.Report, list],
) -> None:
    fig = _titled(drawn[1], "interquartile mean")
    titles = [ax.get_title() for ax in fig.axes]
    assert any("Co-Adaptation (r_RL only)" in t for t in titles)
    assert any(t == "mean over\noptimised designs" for t in titles)  # the typical design too
    assert not _outside(fig)


def test_a_fixed_alpha_gets_no_panel_but_its_value_in_the_title(
    drawn: tuple[report.Report, list],
) -> None:
    """A constant alpha (auto_entropy off) drawn as a panel plots its float noise (an offset of
    "1e-6 + 2e-1" and spikes): the figure says its value instead."""
    fig = _titled(drawn[1], "learner diagnostics")
    titles = [a.get_title() for a in fig.axes if a.get_visible()]
    assert not [t for t in titles if "alpha" in t], titles
    assert fig.get_suptitle().endswith(f"; alpha fixed at {ALPHA:g}")
    data = drawn[0].data["tasks"][ROBOT]["figures"]["diagnostics"]
    assert data["fixed"] == {"alpha": ALPHA}
    assert {t.split(" (")[0] for t in titles if t} == {"Q estimates", "Imitation return",
                                                       "Policy entropy"}  # fmt: skip


def test_curves_with_episodes_without_a_value_have_no_gaps(
    drawn: tuple[report.Report, list],
) -> None:
    fig = _titled(drawn[1], "learner diagnostics")
    for title in ("Q estimates", "Policy entropy"):
        [ax] = [a for a in fig.axes if a.get_title().startswith(title)]
        for line in ax.get_lines():
            y = np.asarray(line.get_ydata(), dtype=float)
            assert y.size and np.isfinite(y).all(), (title, line.get_label())
            x = np.asarray(line.get_xdata(), dtype=float)
            assert x.tolist() == list(range(1, x.size * 2, 2))  # every episode with a value


def test_fig1_of_a_short_run_has_whole_number_rank_ticks(
    drawn: tuple[report.Report, list],
) -> None:
    fig = _titled(drawn[1], "sorted by score")
    (ax,) = fig.axes
    lo, hi = ax.get_xlim()
    ticks = [t for t in ax.get_xticks() if lo <= t <= hi]
    assert len(ticks) >= 2 and all(float(t).is_integer() for t in ticks), ticks


def test_returns_and_order_figures_have_an_env_steps_axis(
    drawn: tuple[report.Report, list], sweep: Path
) -> None:
    rep = drawn[0]
    lengths = [results.load_run(sweep / f"cosil-s{s}").episode_length for s in SEEDS]
    expected = np.cumsum(np.mean(lengths, axis=0))  # every fabricated run: equally many
    for kind, words in (("returns", "episode return"), ("order", "in the order met")):
        np.testing.assert_allclose(rep.data["tasks"][ROBOT]["figures"][kind]["env_steps"], expected)
        fig = _titled(drawn[1], words)
        tops = [c for ax in fig.axes for c in ax.child_axes]
        assert [t.get_xlabel() for t in tops] == ["env steps (mean over the runs shown)"], kind
        # the top axis maps episode k to the steps after it, one to one (margins included)
        forward, inverse = tops[0]._functions
        assert forward(np.array([3.0]))[0] == pytest.approx(expected[2])
        episodes = np.array([-2.0, 0.5, 3.0, 7.5, 100.0])
        np.testing.assert_allclose(inverse(forward(episodes)), episodes)
        assert np.all(np.diff(forward(episodes)) > 0)


# ----------------------------------------------------------------------------- the page
def _runs_table(page: str) -> str:
    start = page.index("<h3>Runs</h3>")
    return page[start : page.index("</table>", start)]


def test_runs_table_rows_are_short_link_their_files_and_note_adoption_once(
    drawn: tuple[report.Report, list], sweep: Path
) -> None:
    rep = drawn[0]
    page = rep.index.read_text()
    table = _runs_table(page)
    rows = re.findall(r"<tr><td title='([^']+)'>([^<]+)</td>", table)
    assert len(rows) == 3 * len(SEEDS)
    for full, short in rows:
        assert Path(full).parent == sweep and short == Path(full).name  # the name, path on hover
    assert "bootstrap episodes adopted" not in table  # no note repeated in every row
    assert table.count("*</td>") == len(rows)
    assert page.count("bootstrap\nepisodes from a shared bootstrap run") == 1
    hrefs = re.findall(r"<a href='([^']+)'>(config\.json|log\.txt)</a>", table)
    assert len(hrefs) == 2 * len(rows)
    for href, name in hrefs:
        target = (rep.out / href).resolve()
        assert target.name == name and target.parent.parent == sweep.resolve()


def test_settings_say_what_differs_between_methods_and_between_runs(
    drawn: tuple[report.Report, list],
) -> None:
    st = drawn[0].data["tasks"][ROBOT]["settings"]
    assert st["methods"] == ["cosil", "coadapt", "coil"]  # the paper's order
    assert st["between"]["pso_particles"] == {"cosil": "64", "coadapt": "32", "coil": "64"}
    assert st["between"]["omega"] == {"cosil": "0.1", "coadapt": "0.0", "coil": "0.1"}
    assert st["within"] == {"seed": {m: ["0", "1"] for m in st["methods"]}}
    assert st["shared"]["robot"] == '"halfcheetah"' and "method" not in st["shared"]
    page = drawn[0].index.read_text()
    assert "What differs between the methods" in page and "<code>pso_particles</code>" in page


def test_the_page_names_the_cosil_of_the_report_and_of_the_runs(
    drawn: tuple[report.Report, list],
) -> None:
    rep = drawn[0]
    version = f"cosil {cosil.__version__}"
    assert rep.data["cosil"].startswith(version + " (commit ")
    made = rep.data["tasks"][ROBOT]["versions"]
    assert list(made) == [rep.data["cosil"]]  # the fabricated runs were made here and now
    page = rep.index.read_text()
    assert f"Written by {rep.data['cosil']}" in page and f"Made by {rep.data['cosil']}" in page


def test_the_best_design_comes_with_its_export_command(drawn: tuple[report.Report, list]) -> None:
    rep = drawn[0]
    page = rep.index.read_text()
    for row in rep.data["tasks"][ROBOT]["table"]:
        command = f"cosil export {row['run']} --design {row['design_id']} --out "
        assert command in page, row["method"]


def test_scores_per_seed_give_the_mean_and_the_final_beside_the_best(
    drawn: tuple[report.Report, list], sweep: Path
) -> None:
    rep = drawn[0]
    ps = rep.data["tasks"][ROBOT]["per_seed"]
    assert ps["seeds"] == list(SEEDS)
    rows = {(r["method"], r["kind"]): r["values"] for r in ps["rows"]}
    for seed in SEEDS:
        run = results.load_run(sweep / f"coil-s{seed}")
        optimised = [d.score for d in run.designs if d.phase != "bootstrap"]
        assert rows["coil", "best"][seed] == max(d.score for d in run.designs)
        assert rows["coil", "mean"][seed] == pytest.approx(np.mean(optimised))
        assert rows["coil", "final"][seed] == run.designs[-1].score
    iv = rep.data["tasks"][ROBOT]["score_intervals"]["methods"]["coil"]
    assert iv["mean_iqm"]["value"] == pytest.approx(np.mean(rows["coil", "mean"]))  # n < 4
    page = rep.index.read_text()
    assert "Scores per seed: best, mean over the optimised designs, final" in page
    assert f"{rows['coil', 'mean'][1]:.1f}" in page


def test_a_one_run_report_leaves_out_the_paired_and_iqm_sections_saying_why(
    tmp_path: Path,
) -> None:
    run = fabricate_run(tmp_path / "only", "cosil", 0, 3)
    rep = report.build_report([run], tmp_path / "out", strips=False, videos=False,
                              bootstrap_reps=REPS)  # fmt: skip
    page = rep.index.read_text()
    assert "<h3>Across seeds" not in page and "<h3>Paired by seed" not in page
    left = rep.data["tasks"][ROBOT]["left_out"]
    assert left["intervals"] in page and "one seed" in left["intervals"]
    assert left["paired"] in page and "no Co-Adaptation (r_RL only) run here" in left["paired"]
    assert not (tmp_path / "out" / f"{ROBOT}-intervals.png").exists()
    assert not (tmp_path / "out" / f"{ROBOT}-paired.png").exists()
    assert "Scores per seed" in page  # the run's own best, mean and final stay
    ref = fabricate_run(tmp_path / "ref", "coadapt", 0, 3)
    rep = report.build_report([ref], tmp_path / "out2", strips=False, videos=False,
                              bootstrap_reps=REPS)  # fmt: skip
    assert "no method but Co-Adaptation (r_RL only) here" in rep.index.read_text()
    other = fabricate_run(tmp_path / "other", "cosil", 1, 3)  # another seed: no pair
    rep = report.build_report([ref, other], tmp_path / "out3", strips=False, videos=False,
                              bootstrap_reps=REPS)  # fmt: skip
    assert "no run of another method has the seed of a Co-Adaptation" in rep.index.read_text()


def _rewrite_designs(run: Path, change) -> None:
    lines = (run / "designs.jsonl").read_text().splitlines()
    records = [change(i, json.loads(line)) for i, line in enumerate(lines)]
    (run / "designs.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))


def test_a_best_design_adopted_from_the_bootstrap_has_no_wall_time_of_its_own(
    tmp_path: Path,
) -> None:
    from cosil.analysis.stats import best_table

    run = fabricate_run(tmp_path / "r", "coadapt", 0, N_DESIGNS, share_bootstrap=True)
    adopt_bootstrap(run)
    rows = (run / "metrics.csv").read_text().splitlines()
    high = [",".join([*r.split(",")[:2], "900.0", *r.split(",")[3:]]) for r in rows[1:5]]
    (run / "metrics.csv").write_text("\n".join([rows[0], *high, *rows[5:]]) + "\n")
    [task] = results.group_runs([results.load_run(run)])
    [row] = best_table(task, None)
    assert row["design_id"] == 0 and row["best_adopted"] and row["wall_time_to_best"] is None
    page = report.build_report([run], tmp_path / "out", strips=False, videos=False).index
    assert "<td>adopted / " in page.read_text()


def test_no_surrogate_rank_figure_without_a_value_to_draw(tmp_path: Path) -> None:
    for seed in SEEDS:
        run = fabricate_run(tmp_path / f"r{seed}", "coadapt", seed, N_DESIGNS)
        unranked = {"surrogate": {"surrogate_rank_corr": None, "surrogate_rank_n": 2}}
        _rewrite_designs(run, lambda i, r, u=unranked: r | (u if i else {}))
    rep = report.build_report([tmp_path], tmp_path / "out", strips=False, videos=False,
                              bootstrap_reps=REPS)  # fmt: skip
    data = rep.data["tasks"][ROBOT]
    assert "surrogate-rank" not in data["figures"]
    assert "no design choice had 3 trained designs" in data["left_out"]["surrogate-rank"]
    assert "no design choice had 3 trained designs" in rep.index.read_text()
    assert not rep.notes  # a short run, not a figure that failed


def test_the_bootstrap_shade_ends_at_the_first_design_change(
    drawn: tuple[report.Report, list],
) -> None:
    fig = _titled(drawn[1], "episode return")
    ax = fig.axes[0]
    [shade] = [p for p in ax.patches if p.get_label() == "bootstrap designs"]
    x0, x1 = shade.get_x(), shade.get_x() + shade.get_width()
    changes = sorted(float(line.get_xdata()[0]) for line in ax.lines if line.get_linestyle() == ":")
    assert (x0, x1) == (0.5, changes[0])  # episode 1's start, halfway past the bootstrap's last


def test_a_figure_of_constants_only_draws_each_around_its_value(tmp_path: Path) -> None:
    run = fabricate_run(tmp_path / "run", "coadapt", 0, N_DESIGNS)
    rows = ["design_id,episode,online_alpha"]
    rng = np.random.default_rng(0)
    for e in range(N_DESIGNS * EPISODES_PER_DESIGN):
        alpha = np.float32(ALPHA) + np.float32(rng.normal(0, 3e-7))
        rows.append(f"{e // EPISODES_PER_DESIGN},{e},{float(alpha)!r}")
    (run / "diagnostics.csv").write_text("\n".join(rows) + "\n")
    loaded = results.load_run(run)
    Recording.made = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(interval_plots, "Figure", Recording)
        data = interval_plots.plot_diagnostics(ROBOT, {"coadapt": [loaded]}, tmp_path / "d.png")
    assert data["fixed"] == {}  # alpha is all there is: drawn, not said
    [fig] = Recording.made
    [ax] = [a for a in fig.axes if a.get_visible() and "alpha" in a.get_title()]
    low, high = ax.get_ylim()
    assert low < ALPHA < high and high - low == pytest.approx(0.04)
    assert ax.yaxis.get_major_formatter().get_offset() == ""
