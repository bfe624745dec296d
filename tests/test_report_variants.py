"""Runs of one method with other settings (an ablation, an older cosil's rule) are reported as
variants beside it, each named by what it changes, never pooled into one method; and the
statistics figures keep long names inside the picture and off the next panel."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from test_report import ROBOT, fabricate_run
from test_report_glitches import Recording, write_diagnostics

from cosil.analysis import discovery, interval_plots, report, results
from cosil.analysis.style import (
    _EXTRA_COLOURS,
    PALETTE,
    colours_for,
    method_color,
    method_label,
    ordered_methods,
)
from cosil.analysis.variants import method_slug, variant_names
from cosil.coadapt.presets import make_config
from cosil.sweep.plan import jsonable

#: the config fields the fabricated runs take from a real config (the rest is their schedule)
KEEP = {"optimiser", "random_samples", "surrogate_states", "omega_opt", "update_demos", "lr"}
RANDOM = "coadapt[optimiser=random,random_samples=1]"
SWAPPED = "cosil[surrogate_states=swapped]"


def config(method: str, seed: int = 0, **overrides: object) -> dict:
    return jsonable(make_config("walker", method, "smoke", seed, **overrides).to_dict())


# ------------------------------------------------------------------------------- the names
def test_runs_that_differ_only_in_seed_files_or_length_keep_the_method_name() -> None:
    configs = [
        config("coadapt", 0),
        config("coadapt", 1, cache_dir="/elsewhere", checkpoint_minutes=5.0),
        config("coadapt", 2, designs=3),  # a shorter run is an unfinished one, not a variant
    ]
    assert variant_names("coadapt", configs) == ["coadapt"] * 3


def test_an_ablation_is_named_by_the_fields_it_changes_from_the_presets() -> None:
    configs = [
        config("coadapt", 0),
        config("coadapt", 0, optimiser="random", random_samples=1),
        config("coadapt", 1, optimiser="random", random_samples=1),
    ]
    assert variant_names("coadapt", configs) == ["coadapt", RANDOM, RANDOM]
    # Neither at its presets: both named, each by its own departures.
    both = [config("cosil", omega_opt=0.0), config("cosil", omega_opt=0.5)]
    assert variant_names("cosil", both) == ["cosil[omega_opt=0.0]", "cosil[omega_opt=0.5]"]


def test_a_config_from_before_a_field_counts_as_it_ran() -> None:
    old = config("cosil")
    del old["surrogate_states"]  # as cosil 0.5 wrote it: Eq. 14 over swapped states
    assert variant_names("cosil", [config("cosil"), old]) == ["cosil", SWAPPED]


def test_a_replayed_design_sequence_is_one_variant_whatever_the_seed_replays() -> None:
    given = [
        config("cosil", s, designs=1, design_sequence=((0.4 + 0.1 * s, 0.45, 0.5, 0.2),))
        for s in (0, 1)
    ]
    names = variant_names("cosil", [config("cosil"), *given])
    assert names == ["cosil", "cosil[design_sequence=given]", "cosil[design_sequence=given]"]


def test_a_robot_without_presets_here_names_every_set() -> None:
    """No set is taken for the method as the paper runs it: which came first decides nothing."""
    configs = [
        {"robot": "nowhere", "method": "cosil", "seed": 0, "lr": 0.01},
        {"robot": "nowhere", "method": "cosil", "seed": 0, "lr": 0.001},
    ]
    assert variant_names("cosil", configs) == ["cosil[lr=0.01]", "cosil[lr=0.001]"]


def test_a_whole_number_in_a_float_field_is_the_same_setting() -> None:
    toml, flag = config("cosil", omega_opt=0.0), config("cosil", 1, omega_opt=0.0)
    toml["omega_opt"] = 0  # as a TOML file writes it
    assert variant_names("cosil", [config("cosil"), toml, flag]) == [
        "cosil", "cosil[omega_opt=0.0]", "cosil[omega_opt=0.0]"
    ]  # fmt: skip


def test_variants_that_read_alike_get_file_names_of_their_own() -> None:
    a, b = 'cosil[markers=["foot","knee"]]', 'cosil[markers=["foot-knee"]]'
    assert method_slug(a) != method_slug(b)
    assert len(method_slug("cosil[" + "x=1," * 100 + "]")) < 100


def test_a_variant_reads_as_its_method_and_its_change_and_follows_its_method() -> None:
    assert method_label(RANDOM) == "Co-Adaptation (r_RL only), optimiser=random, random_samples=1"
    assert method_label("coadapt") == "Co-Adaptation (r_RL only)"
    order = ordered_methods([RANDOM, "mine", SWAPPED, "coadapt", "cosil"])
    assert order == ["cosil", SWAPPED, "coadapt", RANDOM, "mine"]
    assert method_slug(RANDOM).startswith("coadapt-optimiser-random-random_samples-1-")
    assert method_slug("coadapt") == "coadapt"


def test_inside_a_report_no_two_variants_share_a_colour() -> None:
    # Fifteen names whose hashes would give some of them one colour.
    names = [f"cosil[lr={i}]" for i in range(15)]
    assert len({method_color(n) for n in names}) < 15
    with colours_for([*names, "coadapt", "cosil"]):
        inside = {n: method_color(n) for n in names}
        assert method_color("cosil") == "#ff7f0e"  # the paper's four keep theirs
    assert len(set(inside.values())) == 15
    assert "#ff7f0e" not in inside.values() and "#1f77b4" not in inside.values()


# ------------------------------------------------------------------------------ the report
@pytest.fixture(scope="module")
def built(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[report.Report, list[Figure], Path]:
    root = tmp_path_factory.mktemp("variants")

    def run(name: str, method: str, seed: int, **overrides: object) -> None:
        # A whole config as cosil writes it, with the fabricated run's schedule on top.
        full = jsonable(make_config(ROBOT, method, "smoke", seed, **overrides).to_dict())
        fabricate_run(root / name, method, seed, 4, **{k: full[k] for k in full if k in KEEP})
        write_diagnostics(root / name, seed)

    for seed in (0, 1):
        run(f"coadapt-s{seed}", "coadapt", seed)
        run(f"random-s{seed}", "coadapt", seed, optimiser="random", random_samples=1)
        run(f"cosil-s{seed}", "cosil", seed)
        run(f"cosil-old-s{seed}", "cosil", seed)
        old = root / f"cosil-old-s{seed}" / "config.json"  # as cosil 0.5 wrote it: no field
        old.write_text(json.dumps({k: v for k, v in json.loads(old.read_text()).items()
                                   if k != "surrogate_states"}))  # fmt: skip
    out = tmp_path_factory.mktemp("variants-report")
    Recording.made = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(interval_plots, "Figure", Recording)
        rep = report.build_report([root], out, strips=False, videos=False, bootstrap_reps=100)
    return rep, list(Recording.made), root


def test_variants_are_reported_beside_their_method_not_pooled(built) -> None:
    rep = built[0]
    [task] = results.group_runs(discovery.load_runs([built[2]])[0])
    assert {m: [r.seed for r in rs] for m, rs in task.runs_by_method.items()} == {
        "coadapt": [0, 1],
        RANDOM: [0, 1],
        "cosil": [0, 1],
        SWAPPED: [0, 1],
    }
    data = rep.data["tasks"][ROBOT]
    assert data["settings"]["methods"] == ["cosil", SWAPPED, "coadapt", RANDOM]
    between = data["settings"]["between"]
    assert between["optimiser"][RANDOM] == '"random"' and between["optimiser"]["coadapt"] == '"pso"'
    assert between["surrogate_states"][SWAPPED] == '"swapped"'  # as it ran, not null
    # Each variant is paired with Co-Adaptation on its seeds.
    comparisons = data["paired"]["comparisons"]
    assert {m: e["n"] for m, e in comparisons.items()} == {"cosil": 2, SWAPPED: 2, RANDOM: 2}
    # One colour per variant, the same in each figure's data, none shared.
    colours = {m: e["color"] for m, e in comparisons.items()}
    assert colours["cosil"] == PALETTE["cosil"]  # then the variants, in report order
    assert [colours[SWAPPED], colours[RANDOM]] == list(_EXTRA_COLOURS[:2])
    assert all(data["score_intervals"]["methods"][m]["color"] == c for m, c in colours.items())
    page = rep.index.read_text()
    assert "Co-Adaptation (r_RL only), optimiser=random, random_samples=1" in page
    assert f"--out {ROBOT}-{method_slug(RANDOM)}-best" in page


def _boxes(fig: Figure) -> list:
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    return [ax.get_tightbbox(renderer) for ax in fig.axes if ax.get_visible()]


def test_long_names_stay_inside_the_figure_and_off_the_next_panel(built) -> None:
    figures = built[1]
    assert len(figures) == 4  # intervals, paired, design drop, diagnostics
    for fig in figures:
        boxes, edge = _boxes(fig), fig.bbox
        for box in boxes:
            assert edge.x0 - 1 <= box.x0 and box.x1 <= edge.x1 + 1, fig.get_suptitle()
            assert edge.y0 - 1 <= box.y0 and box.y1 <= edge.y1 + 1, fig.get_suptitle()
        for a, b in itertools.combinations(boxes, 2):
            overlap_x = min(a.x1, b.x1) - max(a.x0, b.x0)
            overlap_y = min(a.y1, b.y1) - max(a.y0, b.y0)
            assert overlap_x <= 1 or overlap_y <= 1, fig.get_suptitle()


def test_each_panel_names_the_methods_once_on_the_left(built) -> None:
    [fig] = [f for f in built[1] if "paired by seed" in f.get_suptitle()]
    shown = [[t.get_text() for t in ax.get_yticklabels() if t.get_visible() and t.get_text()]
             for ax in fig.axes]  # fmt: skip
    assert len(shown[0]) == 3 and all(not s for s in shown[1:])
    assert any("optimiser=random" in s.replace("\n", " ") for s in shown[0])


def test_a_variant_can_be_the_paired_reference_by_its_name(built, capsys) -> None:
    from cosil.analysis.paired import paired_differences
    from cosil.cli import main as cli_main

    [task] = results.group_runs(discovery.load_runs([built[2]])[0])
    paired = paired_differences(task.runs_by_method, reference=RANDOM, reps=50)
    assert {m: e["n"] for m, e in paired["comparisons"].items()} == {
        "cosil": 2, SWAPPED: 2, "coadapt": 2
    }  # fmt: skip
    missing = paired_differences(task.runs_by_method, reference="coadapt[lr=1]", reps=50)
    assert f"(here: cosil, {SWAPPED}, coadapt, {RANDOM})" in missing["notes"][0]
    # The flag takes a variant's name; a name that is no method is refused before any work.
    with pytest.raises(SystemExit) as stop:
        cli_main(["report", str(built[2]), "--paired-reference", "coadpt[x=1]"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "'coadpt[x=1]' is no method" in err and "coadapt[optimiser=random" in err
