"""Marks a reader can see: legends beside the curves, never over them; a bar's mean visible on
COIL's black; no mark on an axes' edge; bands that stay where the values can be and show the
spread their title names; and the page naming what it shows (the paper's figures, the
parameters, no empty per-design column)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgb, to_rgba
from matplotlib.figure import Figure
from test_report import EPISODES_PER_DESIGN, ROBOT, fabricate_run
from test_report_glitches import Recording

from cosil.analysis import diagnostics, interval_plots, plots, report, results, strip, style

SEEDS = (0, 1, 2)
N_DESIGNS = 4
ALPHA = 0.2
#: per seed: the demonstration set's mean, min and max return (seeds far apart: the std of the
#: mean across seeds is wider than the mean of the mins and maxes)
DEMO = {0: (100.0, 95.0, 105.0), 1: (300.0, 295.0, 305.0), 2: (200.0, 195.0, 205.0)}


def write_diagnostics(run: Path, seed: int) -> None:
    """Q_RL and Q_IL, the demonstration set, a fixed alpha (with float32 noise), entropy."""
    rng = np.random.default_rng(seed)
    lines = ["design_id,episode,online_q_rl,online_q_il,online_alpha,online_entropy,"
             "demo_return_mean,demo_return_min,demo_return_max"]  # fmt: skip
    for e in range(N_DESIGNS * EPISODES_PER_DESIGN):
        alpha = float(np.float32(ALPHA) + np.float32(rng.normal(0, 3e-7)))
        demo = ",".join(f"{v + e}" for v in DEMO[seed])
        row = f"{e // EPISODES_PER_DESIGN},{e},{10.0 + e},{5.0 - e},{alpha!r},{-e / 10},{demo}"
        lines.append(row)
    (run / "diagnostics.csv").write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def drawn(tmp_path_factory: pytest.TempPathFactory) -> tuple[report.Report, list[Figure]]:
    root = tmp_path_factory.mktemp("marks-sweep")
    for method in ("cosil", "coadapt", "coil"):
        for seed in SEEDS:
            run = fabricate_run(root / f"{method}-s{seed}", method, seed, N_DESIGNS,
                                share_bootstrap=True)  # fmt: skip
            write_diagnostics(run, seed)
    Recording.made = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "Figure", Recording)
        mp.setattr(interval_plots, "Figure", Recording)
        out = tmp_path_factory.mktemp("marks-report")
        rep = report.build_report([root], out, strips=False, videos=False, bootstrap_reps=100)
    return rep, list(Recording.made)


def _titled(figures: list[Figure], words: str) -> Figure:
    def text(f: Figure) -> str:
        return " ".join([f.get_suptitle(), *(a.get_title() for a in f.axes)])

    [fig] = [f for f in figures if words in text(f)]
    FigureCanvasAgg(fig).draw()
    return fig


def _overlap(a, b) -> bool:
    return min(a.x1, b.x1) - max(a.x0, b.x0) > 1 and min(a.y1, b.y1) - max(a.y0, b.y0) > 1


def _legends_off_the_data(fig: Figure) -> None:
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    legends = [*fig.legends, *(a.get_legend() for a in fig.axes if a.get_legend())]
    assert legends, fig.get_suptitle()
    data = [a for a in fig.axes if a.get_visible() and a.axison and a.get_lines()]
    for legend in legends:
        box = legend.get_window_extent(renderer)
        assert fig.bbox.x0 - 1 <= box.x0 and box.x1 <= fig.bbox.x1 + 1, fig.get_suptitle()
        assert fig.bbox.y0 - 1 <= box.y0 and box.y1 <= fig.bbox.y1 + 1, fig.get_suptitle()
        for ax in data:
            assert not _overlap(box, ax.get_window_extent(renderer)), (
                fig.get_suptitle(), ax.get_title()
            )  # fmt: skip


# ----------------------------------------------------------------------------- legends
def test_legends_lie_beside_the_data_not_over_it(drawn: tuple[report.Report, list]) -> None:
    for words in ("sorted by score", "in the order met", "episode return",
                  "design parameters over the run", "learner diagnostics"):  # fmt: skip
        _legends_off_the_data(_titled(drawn[1], words))


def test_the_surrogate_rank_legend_lies_beside_the_data(tmp_path: Path) -> None:
    e = {"per_seed": [[0.5, -0.2, None, 0.9]], "mean": [0.5, -0.2, None, 0.9],
         "design": [1, 2, 3, 4], "seeds": [0]}  # fmt: skip
    Recording.made = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(interval_plots, "Figure", Recording)
        interval_plots.plot_surrogate_rank(ROBOT, {"methods": {"coil": e}}, tmp_path / "s.png")
    [fig] = Recording.made
    FigureCanvasAgg(fig).draw()
    _legends_off_the_data(fig)


# ----------------------------------------------------------------------------- bars
def _luminance(rgb) -> float:
    lin = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in rgb]
    return 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]


def _contrast(a, b) -> float:
    la, lb = sorted((_luminance(a), _luminance(b)))
    return (lb + 0.05) / (la + 0.05)


def _interval_axes(drawn: tuple[report.Report, list]) -> list:
    figs = [_titled(drawn[1], w) for w in ("interquartile mean", "paired by seed",
                                          "return at a design change")]  # fmt: skip
    return [a for f in figs for a in f.axes if a.get_visible() and a.patches]


def test_a_mark_on_a_bar_contrasts_with_the_bar_even_on_black(
    drawn: tuple[report.Report, list],
) -> None:
    checked = set()
    for ax in _interval_axes(drawn):
        for marks in [c for c in ax.collections if isinstance(c, LineCollection)]:  # vlines
            for seg, colour in zip(marks.get_segments(), marks.get_colors(), strict=False):
                x, y = seg[0][0], float(np.mean(seg[:, 1]))
                [bar] = [p for p in ax.patches
                         if p.get_y() <= y <= p.get_y() + p.get_height()
                         and p.get_x() <= x <= p.get_x() + p.get_width()]  # fmt: skip
                r, g, b, a = to_rgba(bar.get_facecolor())
                fill = [a * c + (1 - a) for c in (r, g, b)]  # over the white axes
                assert _contrast(fill, colour[:3]) >= 3.0, (ax.get_title(), fill, colour)
                checked.add(to_rgb(bar.get_facecolor()))
    assert (0.0, 0.0, 0.0) in checked  # COIL's bar was among them
    assert style.mark_colour("#000000", 0.75) == "#ffffff"
    assert style.mark_colour("#ff7f0e", 0.75) == "#000000"


def test_no_bar_or_point_sits_on_the_axes_edge(drawn: tuple[report.Report, list]) -> None:
    for ax in _interval_axes(drawn):
        lo, hi = ax.get_xlim()
        xs = [x for p in ax.patches for x in (p.get_x(), p.get_x() + p.get_width())]
        for c in ax.collections:  # the means (vlines) and the paired differences (dots)
            if isinstance(c, LineCollection):
                xs += [s[0][0] for s in c.get_segments()]
            else:
                xs += list(np.asarray(c.get_offsets())[:, 0])
        inside = 0.01 * (hi - lo)
        assert all(lo + inside < x < hi - inside for x in xs), (ax.get_title(), lo, hi, xs)


# ----------------------------------------------------------------------------- bands
def _bands(ax) -> list[np.ndarray]:
    return [p.vertices for c in ax.collections if not c.get_label().startswith("bootstrap")
            for p in c.get_paths()]  # fmt: skip


def test_the_demo_set_band_is_the_spread_across_seeds_as_its_title_says(
    drawn: tuple[report.Report, list],
) -> None:
    # The seeds' mean demo returns are 100, 300 and 200 apart from the episode: std 81.6 around
    # their mean, far wider than the mean of the mins and maxes; the band shows that spread.
    fig = _titled(drawn[1], "learner diagnostics")
    [ax] = [a for a in fig.axes if a.get_title().startswith("Demonstration set")]
    spread = float(np.std([v[0] for v in DEMO.values()]))
    means = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]
    x, mean = means[0].get_xdata(), means[0].get_ydata()
    bands = _bands(ax)
    assert bands
    for vertices in bands:
        off = np.abs(vertices[:, 1] - np.interp(vertices[:, 0], x, mean))
        assert np.allclose(off, spread, atol=1e-6)


def test_a_design_parameter_band_stays_inside_the_design_box(tmp_path: Path) -> None:
    names, (low, high), default, _ = results.robot_space(ROBOT)
    runs = []
    for seed, corner in zip(SEEDS, (low, low, high), strict=True):  # mean - std < low
        run = fabricate_run(tmp_path / f"r{seed}", "cosil", seed, N_DESIGNS)
        lines = (run / "designs.jsonl").read_text().splitlines()
        records = [json.loads(line) | {"design": list(corner)} for line in lines]
        (run / "designs.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
        runs.append(results.load_run(run))
    Recording.made = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "Figure", Recording)
        plots.plot_design_parameters(ROBOT, {"cosil": runs}, tmp_path / "p.png", names=names,
                                     bounds=(low, high), default=default)  # fmt: skip
    [fig] = Recording.made
    panels = [a for a in fig.axes if a.get_visible()]
    assert len(panels) == len(names)
    for i, ax in enumerate(panels):
        [band] = _bands(ax)
        assert low[i] - 1e-12 <= band[:, 1].min() and band[:, 1].max() <= high[i] + 1e-12
        assert ax.get_ylabel() == "design parameter"  # lengths, or Go1's angle: no one unit


# ----------------------------------------------------------------------------- diagnostics
def _methods(values: list[float]) -> dict:
    series = {"mean": values, "std": [0.0] * len(values)}
    return {"cosil": {"columns": {"online_alpha": series}}}


def test_only_a_constant_panel_is_fixed() -> None:
    [panel] = [p for p in diagnostics.PANELS if p.ylabel == "alpha"]
    noisy = [0.2 + 1e-7 * (-1) ** i for i in range(10)]
    assert diagnostics.fixed_value(panel, _methods(noisy)) == 0.2
    assert diagnostics.fixed_value(panel, _methods([0.2, 0.19, None])) is None  # auto_entropy
    assert diagnostics.fixed_value(panel, _methods([None])) is None


# ----------------------------------------------------------------------------- the page
def test_captions_name_the_paper_figures_and_the_exploration_row_its_parameters(
    drawn: tuple[report.Report, list],
) -> None:
    rep = drawn[0]
    page = rep.index.read_text()
    for n in (1, 4, 5):
        assert f"(paper Fig. {n})</figcaption>" in page
    assert "<figcaption>Fig. " not in page
    names = results.robot_space(ROBOT)[0]
    stds = rep.data["tasks"][ROBOT]["exploration"]["methods"]["cosil"]["param_std"]
    row = ", ".join(f"{n} {v:.2f}" for n, v in zip(names, stds, strict=True))
    assert f"<td>{row}</td>" in page
    assert "per parameter, its mean over the runs" in page


def test_no_per_design_column_when_no_pair_replayed_designs(
    drawn: tuple[report.Report, list],
) -> None:
    rep = drawn[0]
    paired = rep.data["tasks"][ROBOT]["paired"]
    assert paired["comparisons"] and not any(
        e["per_design"]["n"] for e in paired["comparisons"].values()
    )
    page = rep.index.read_text()
    section = page[page.index("<h3>Paired by seed") : page.index("<h3>Return at a design")]
    for gone in ("per design", "seeds / designs", "per-design differences", "Per design:"):
        assert gone not in section


def test_a_strip_tile_is_labelled_by_its_design_id_alone() -> None:
    record = results.DesignRecord(3, (0.4, 0.5), 12.0, 12.0, 2, 6, "bootstrap", None)
    head = strip.design_label(record, ["a", "b"]).splitlines()[0]
    assert head == "design 3  score 12.0 (bootstrap)"  # no "1." beside it


def test_one_episode_is_no_fixed_value() -> None:
    [panel] = [p for p in diagnostics.PANELS if p.ylabel == "alpha"]
    one = {"m": {"columns": {"online_alpha": {"mean": [0.3], "std": [0.0]}}}}
    assert diagnostics.fixed_value(panel, one) is None
    two = {"m": {"columns": {"online_alpha": {"mean": [0.2, 0.2], "std": [0.0, 0.0]}}}}
    assert diagnostics.fixed_value(panel, two) == 0.2
