"""cosil report / cosil video: figures, HTML, video, and their data checked against the logs."""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import shutil
import subprocess
import sys
import time
import warnings
from collections import defaultdict
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from policies import SinePolicy

import cosil
from cosil.analysis import discovery, plots, report, results, stats, style
from cosil.cli import render as render_cli
from cosil.cli import report as report_cli
from cosil.cli import video as video_cli
from cosil.coadapt.score import design_score
from cosil.runs.metrics import DesignLog, EpisodeLog
from cosil.runs.rundir import RunDir

ROBOT = "halfcheetah"
METHODS = ("cosil", "coadapt")
SEEDS = (0, 1)
EPISODES_PER_DESIGN = 4
DESIGNS = (6, 5)  # designs per seed: unequal, so rank alignment has to truncate


def fabricate_run(
    path: Path, method: str, seed: int, n_designs: int, **config_extra: object
) -> Path:
    """A finished run directory in the co-design loop's exact layout: 1 bootstrap design,
    then optimised ones, ``EPISODES_PER_DESIGN`` episodes each, designs inside the bounds."""
    env = cosil.envs.make(ROBOT).unwrapped
    low, high = env.design_space.low, env.design_space.high
    rng = np.random.default_rng(100 * seed + len(method))
    config = {
        "robot": ROBOT,
        "method": method,
        "seed": seed,
        "preset": "smoke",
        "designs": n_designs - 1,
        "bootstrap_designs": 1,
        "episodes_per_design": EPISODES_PER_DESIGN,
        "max_episode_steps": 25,
        "score_top_fraction": 0.2,
        "omega": 0.0 if method == "coadapt" else 0.1,
        **config_extra,
    }
    run = RunDir.create(path, config)
    t = time.time()
    episode = 0
    with EpisodeLog(run.metrics_path) as ep_log, DesignLog(run.designs_path) as d_log:
        for did in range(n_designs):
            design = rng.uniform(low, high)
            returns = []
            for _ in range(EPISODES_PER_DESIGN):
                t += 3.0
                r = float(50.0 * did + 20.0 * episode / EPISODES_PER_DESIGN + rng.normal(0, 15))
                returns.append(r)
                ep_log.append(
                    design_id=did,
                    episode=episode,
                    env_return=r,
                    il_return=None if method == "coadapt" else float(rng.normal(0, 1)),
                    episode_length=25,
                    unstable=False,
                    wall_time=t,
                )
                episode += 1
            d_log.append(
                did,
                design,
                design_score(returns),
                EPISODES_PER_DESIGN,
                None if did == 0 else {"best_value": 1.0},
                phase="bootstrap" if did == 0 else "optimised",
                wall_time=t,
            )
    run.set_status("completed")
    run.release()  # finished: no process writes it any more
    return path


def sine_loader(run_dir: Path, design_id: int) -> SinePolicy:
    assert (run_dir / "config.json").is_file()
    return SinePolicy(cosil.envs.make(ROBOT).action_space.shape[0])


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sweep")
    for method in METHODS:
        for seed, n in zip(SEEDS, DESIGNS, strict=True):
            fabricate_run(root / f"{ROBOT}-{method}-s{seed}", method, seed, n)
    return root


class RecordingFigure(Figure):
    """A matplotlib Figure that remembers every instance, so tests can read what was drawn."""

    made: list[Figure] = []

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        RecordingFigure.made.append(self)


@pytest.fixture(scope="module")
def drawn(sweep: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[report.Report, list]:
    """The report of the fabricated sweep, and the figures it drew."""
    out = tmp_path_factory.mktemp("report")
    runs = sorted(p for p in sweep.iterdir())
    RecordingFigure.made = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "Figure", RecordingFigure)
        rep = report.build_report(
            runs,  # run directories given one by one (the sweep directory is tested below)
            out,
            max_strip_designs=3,
            tile=(96, 72),
            video_steps=8,
            video_size=(96, 72),
            policy_loader=sine_loader,
            bootstrap_reps=200,  # the intervals' values are test_analysis_report's
        )
    return rep, RecordingFigure.made


@pytest.fixture(scope="module")
def built(drawn: tuple[report.Report, list]) -> report.Report:
    return drawn[0]


def _recomputed(run_dir: Path) -> list[float]:
    """Each design's score straight from metrics.csv, in design order."""
    returns: dict[int, list[float]] = defaultdict(list)
    with open(run_dir / "metrics.csv", newline="") as f:
        for row in csv.DictReader(f):
            returns[int(row["design_id"])].append(float(row["env_return"]))
    return [design_score(returns[d]) for d in sorted(returns)]


# ----------------------------------------------------------------------------- the report
def test_every_figure_and_the_html_exist_and_are_referenced(built: report.Report) -> None:
    out = built.out
    expected = [
        f"{ROBOT}-sorted.png",
        f"{ROBOT}-order.png",
        f"{ROBOT}-design-params.png",
        f"{ROBOT}-returns.png",
        *(f"{ROBOT}-{k}.{ext}" for k in ("intervals", "design-drop") for ext in ("png", "svg")),
        *(f"{ROBOT}-{m}-strip.png" for m in METHODS),
        *(f"{ROBOT}-{m}-best.mp4" for m in METHODS),
        "report.json",
        "index.html",
    ]
    for name in expected:
        path = out / name
        assert path.is_file() and path.stat().st_size > 1000, name
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = (out / "index.html").read_text()
    refs = set(re.findall(r"(?:src|href)='([^'#]+)'", page))
    for name in expected[:-1]:
        assert name in refs, name
    for ref in refs:  # every reference is relative and resolves beside index.html
        assert not ref.startswith(("/", "http")) and (out / ref).is_file(), ref
    assert "<table>" in page and "halfcheetah" in page
    assert not built.notes, built.notes  # nothing was skipped
    assert not list(out.glob(".*")), "temporary files left behind"


def test_sorted_figure_data_equals_scores_recomputed_from_metrics(
    built: report.Report, sweep: Path
) -> None:
    fig1 = built.data["tasks"][ROBOT]["figures"]["sorted"]
    assert set(fig1["methods"]) == set(METHODS)
    n = min(DESIGNS)
    for method in METHODS:
        entry = fig1["methods"][method]
        per_seed = [sorted(_recomputed(sweep / f"{ROBOT}-{method}-s{s}")) for s in SEEDS]
        assert entry["seeds"] == list(SEEDS)
        np.testing.assert_allclose(entry["per_seed"][0], per_seed[0])
        np.testing.assert_allclose(entry["per_seed"][1], per_seed[1])
        stack = np.array([p[:n] for p in per_seed])
        assert entry["rank"] == list(range(1, n + 1))
        np.testing.assert_allclose(entry["mean"], stack.mean(axis=0))
        np.testing.assert_allclose(entry["std"], stack.std(axis=0))
        assert entry["truncated_from"] == max(DESIGNS)
        assert np.all(np.diff(entry["mean"]) >= 0)  # worst to best


def test_order_figure_is_scores_in_design_order_against_cumulative_episodes(
    built: report.Report, sweep: Path
) -> None:
    fig4 = built.data["tasks"][ROBOT]["figures"]["order"]
    n = min(DESIGNS)
    for method in METHODS:
        entry = fig4["methods"][method]
        scores = [_recomputed(sweep / f"{ROBOT}-{method}-s{s}")[:n] for s in SEEDS]
        np.testing.assert_allclose(entry["mean"], np.mean(scores, axis=0))
        assert entry["episodes"] == [EPISODES_PER_DESIGN * (k + 1) for k in range(n)]


def test_design_parameter_figure_shows_bounds_and_the_logged_designs(
    built: report.Report, sweep: Path
) -> None:
    fig5 = built.data["tasks"][ROBOT]["figures"]["design-params"]
    env = cosil.envs.make(ROBOT).unwrapped
    assert fig5["names"] == list(env.design_names)
    np.testing.assert_allclose(fig5["low"], env.design_space.low)
    np.testing.assert_allclose(fig5["high"], env.design_space.high)
    logged = [
        json.loads(line)["design"]
        for line in (sweep / f"{ROBOT}-cosil-s0" / "designs.jsonl").read_text().splitlines()
    ]
    np.testing.assert_allclose(fig5["methods"]["cosil"]["per_seed"][0], logged[: min(DESIGNS)])


def test_return_figure_marks_every_design_change(built: report.Report) -> None:
    fig = built.data["tasks"][ROBOT]["figures"]["returns"]
    n_episodes = min(DESIGNS) * EPISODES_PER_DESIGN
    assert fig["methods"]["cosil"]["episodes"] == list(range(1, n_episodes + 1))
    assert fig["design_changes"] == [EPISODES_PER_DESIGN * k for k in range(1, max(DESIGNS))]


#: The paper's colours (CoSIL orange, Co-Adaptation blue), written out here, not read from the code.
EXPECTED_COLOURS = {"cosil": "#ff7f0e", "coadapt": "#1f77b4"}
EXPECTED_LABELS = {"cosil": "CoSIL", "coadapt": "Co-Adaptation (r_RL only)"}


def _drawn_colours(fig: Figure) -> tuple[dict[str, set[str]], set[str]]:
    """Legend label -> hex colours of the lines drawn under it, and the bands' colours."""
    lines: dict[str, set[str]] = defaultdict(set)
    bands: set[str] = set()
    for ax in fig.axes:
        for line in ax.get_lines():
            lines[line.get_label()].add(to_hex(line.get_color()))
        bands.update(to_hex(c.get_facecolor()[0]) for c in ax.collections)  # fill_between
    return lines, bands


def test_colours_are_fixed_per_method_in_every_figure(drawn: tuple[report.Report, list]) -> None:
    built, figures = drawn
    titled = {
        " ".join([fig.get_suptitle(), *(ax.get_title() for ax in fig.axes)]): fig for fig in figures
    }
    kinds = {
        "sorted": "sorted by score",
        "order": "in the order met",
        "design-params": "design parameters over the run",
        "returns": "episode return",
    }
    for kind, words in kinds.items():
        [fig] = [f for title, f in titled.items() if words in title]
        lines, bands = _drawn_colours(fig)
        assert bands == set(EXPECTED_COLOURS.values()), (kind, bands)  # each method's std band
        for method, colour in EXPECTED_COLOURS.items():
            label = f"{EXPECTED_LABELS[method]} (n={len(SEEDS)})"
            assert lines[label] == {colour}, (kind, method, lines[label])
            entry = built.data["tasks"][ROBOT]["figures"][kind]["methods"][method]
            assert entry["color"] == colour, (kind, method)
    rows = {r["method"]: r["color"] for r in built.data["tasks"][ROBOT]["table"]}
    assert rows == EXPECTED_COLOURS
    page = (built.out / "index.html").read_text()
    for colour in EXPECTED_COLOURS.values():
        assert f"background:{colour}" in page
    # Another method's colour comes from its name alone: the same in every process (Python's
    # str hash, which differs per process, must not pick it) and none of the paper's four.
    names = ["my-method", "sac-ablation", "cosil-v2"]
    code = (
        f"from cosil.analysis.style import method_color; print([method_color(m) for m in {names}])"
    )
    seen = {
        subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            env={**os.environ, "PYTHONHASHSEED": seed},
        ).stdout  # fmt: skip
        for seed in ("1", "2")
    }
    assert seen == {f"{[style.method_color(m) for m in names]}\n"}
    assert not {style.method_color(m) for m in names} & set(style.PALETTE.values())


def test_table_lists_the_best_design_per_method(built: report.Report, sweep: Path) -> None:
    rows = {r["method"]: r for r in built.data["tasks"][ROBOT]["table"]}
    for method in METHODS:
        best = max(
            (score, seed, did)
            for seed in SEEDS
            for did, score in enumerate(_recomputed(sweep / f"{ROBOT}-{method}-s{seed}"))
        )
        row = rows[method]
        assert (row["best_score"], row["seed"], row["design_id"]) == pytest.approx(best)
        assert row["episodes_to_best"] == EPISODES_PER_DESIGN * (row["design_id"] + 1)
        assert list(row["design"]) == list(cosil.envs.make(ROBOT).unwrapped.design_names)
        assert 0 < row["wall_time_to_best"] <= row["wall_time_total"]
    page = (built.out / "index.html").read_text()
    assert f"{rows['cosil']['best_score']:.1f}" in page


def test_html_escapes_hostile_run_names_and_config_values(tmp_path: Path) -> None:
    hostile = "<script>alert(1)</script>"
    run = fabricate_run(tmp_path / "runs" / hostile, "cosil", 0, 2, preset=f"'>{hostile}")
    rep = report.build_report([run.parent], tmp_path / "out", strips=False, videos=False)
    page = rep.index.read_text()
    assert "<script" not in page
    # the run's path (on hover, in its config.json link, in the export command), the preset
    assert page.count("&lt;script&gt;alert(1)&lt;/script&gt;") == 4
    assert f"cosil export &#39;{str(run).replace('<', '&lt;').replace('>', '&gt;')}&#39;" in page
    assert "&#39;&gt;&lt;script&gt;" in page  # the quote cannot end an attribute
    assert rep.data["runs"] == [str(run)]  # report.json keeps the raw value


def test_strip_shows_designs_in_evolved_order(built: report.Report) -> None:
    strip = built.data["tasks"][ROBOT]["figures"]["cosil-strip"]
    assert strip["design_ids"] == sorted(strip["design_ids"]) and len(strip["design_ids"]) == 3
    lines = (Path(strip["run"]) / "designs.jsonl").read_text().splitlines()
    designs = [json.loads(line)["design_id"] for line in lines]
    assert len(designs) > 3  # more designs than the strip holds: it had to choose
    assert strip["design_ids"][0] == designs[0] and strip["design_ids"][-1] == designs[-1]
    assert stats.strip_indices(20, 10)[-1] == 19 and len(stats.strip_indices(20, 10)) == 10


# ----------------------------------------------------------------------------- rendering
def test_missing_gl_gives_a_note_naming_the_package_and_the_rest_is_written(
    sweep: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import cosil.envs.offscreen

    def no_gl() -> None:
        raise RuntimeError("gladLoadGL error")

    monkeypatch.setattr(cosil.envs.offscreen, "_shared_context", no_gl)
    rep = report.build_report(
        [sweep],
        tmp_path,
        max_strip_designs=2,
        tile=(64, 48),
        video_steps=4,
        video_size=(64, 48),
        policy_loader=sine_loader,
        bootstrap_reps=200,
    )
    page = (tmp_path / "index.html").read_text()
    assert "libegl1" in page and "MUJOCO_GL" in page
    assert not list(tmp_path.glob("*-strip.png")) and not list(tmp_path.glob("*.mp4"))
    for kind in ("sorted", "order", "design-params", "returns"):
        assert (tmp_path / f"{ROBOT}-{kind}.png").is_file()
        assert f"{ROBOT}-{kind}.png" in page
    assert any("libegl1" in n for n in rep.notes)


# ----------------------------------------------------------------------------- input, CLI
def test_a_dir_without_runs_is_a_clear_error(tmp_path: Path) -> None:
    (tmp_path / "empty" / "deeper").mkdir(parents=True)
    with pytest.raises(ValueError, match=re.escape(str(tmp_path / "empty")) + ".*not a cosil run"):
        report.build_report([tmp_path / "empty"], tmp_path / "out")
    with pytest.raises(ValueError, match="missing does not exist; expected a run directory"):
        discovery.discover_runs([tmp_path / "missing"])
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValueError, match="afile is not a directory; expected a run directory"):
        discovery.discover_runs([tmp_path / "afile"])
    assert not (tmp_path / "out").exists()  # nothing written before the input is checked


def test_an_unreadable_run_inside_a_sweep_is_left_out_with_a_note(tmp_path: Path) -> None:
    good = fabricate_run(tmp_path / "sweep" / "a", "cosil", 0, 2)
    bad = fabricate_run(tmp_path / "sweep" / "b", "coadapt", 0, 2)
    (bad / "metrics.csv").write_text("design_id,episode\n0,0\n")  # a header that lacks columns
    rep = report.build_report([tmp_path / "sweep"], tmp_path / "out", strips=False, videos=False)
    assert rep.data["runs"] == [str(good)]
    assert any(str(bad / "metrics.csv") in n and "header lacks" in n for n in rep.notes)
    with pytest.raises(ValueError, match="header lacks"):  # named itself: refused
        report.build_report([good, bad], tmp_path / "out2", strips=False, videos=False)
    shutil.rmtree(good)
    with pytest.raises(ValueError, match="header lacks"):  # nothing readable: refused
        report.build_report([tmp_path / "sweep"], tmp_path / "out3", strips=False, videos=False)
    assert not (tmp_path / "out2").exists() and not (tmp_path / "out3").exists()


def test_unfinished_runs_are_named_and_a_running_run_without_writer_reads_interrupted(
    tmp_path: Path,
) -> None:
    done = fabricate_run(tmp_path / "s" / "a", "cosil", 0, 3)
    stopped = fabricate_run(tmp_path / "s" / "b", "cosil", 1, 2)
    killed = fabricate_run(tmp_path / "s" / "c", "cosil", 2, 2)
    RunDir(stopped).set_status("stopped", "continue with cosil resume")
    RunDir(killed).set_status("running")  # and no process holds its lock: it was killed
    rep = report.build_report([tmp_path / "s"], tmp_path / "out", strips=False, videos=False)
    status = {Path(r["run"]).name: r["status"] for r in rep.data["tasks"][ROBOT]["runs"]}
    assert status == {"a": "completed", "b": "stopped", "c": "interrupted"}
    (note,) = [n for n in rep.notes if "not completed" in n]
    assert "2 runs not completed: b (stopped, 2 designs), c (interrupted, 2 designs)" in note
    assert f"{done.name} (" not in note
    meta = json.loads((killed / "meta.json").read_text())
    (killed / "meta.json").write_text(json.dumps(meta | {"hostname": "another-node"}))
    assert results.load_run(killed).status == "running"  # its writer may be live over there
    (killed / "meta.json").write_text(json.dumps(meta))
    live = RunDir.open(killed, writer=True)  # a live writer (this process): it is running
    try:
        assert results.load_run(killed).status == "running"
    finally:
        live.release()


def test_a_live_run_skips_torn_rows_and_unfinished_designs(tmp_path: Path) -> None:
    run = fabricate_run(tmp_path / "run", "cosil", 0, 3)
    with open(run / "metrics.csv", "a") as f:
        f.write(f"3,12,999.0,,25,0,{time.time()}\n3,13,99")  # design 3 in progress, a torn last row
    data = results.load_run(run)
    assert [d.design_id for d in data.designs] == [0, 1, 2]
    assert data.n_episodes == 13 and data.env_return[-1] == 999.0
    assert np.isnan(
        results.load_run(fabricate_run(tmp_path / "c", "coadapt", 0, 1)).il_return
    ).all()


def test_wall_time_counts_from_the_start_even_with_adopted_bootstrap_rows(tmp_path: Path) -> None:
    run = fabricate_run(tmp_path / "run", "cosil", 0, 3)
    meta = json.loads((run / "meta.json").read_text())
    rows = results.load_run(run)
    first, last = rows.wall_time.min(), rows.wall_time.max()
    assert rows.elapsed() == pytest.approx(last - rows.start_time)  # its own rows: from start
    assert rows.adopted_episodes == 0
    # as a run that adopted design 0 from a shared bootstrap run: it started after those rows
    start = first + 3.0 * (EPISODES_PER_DESIGN - 1) + 1.0  # after design 0 (3 s an episode)
    meta["start_time"] = datetime.fromtimestamp(start, UTC).isoformat()
    (run / "meta.json").write_text(json.dumps(meta))
    adopter = results.load_run(run)
    assert adopter.elapsed() == pytest.approx(last - start)
    assert adopter.elapsed() < last - first
    assert adopter.adopted_episodes == EPISODES_PER_DESIGN and not adopter.notes
    task = results.Task("t", ROBOT, {"cosil": [adopter]})
    assert stats.best_table(task, None)[0]["wall_time_total"] == pytest.approx(adopter.elapsed())
    assert stats.run_row(adopter)["adopted_episodes"] == EPISODES_PER_DESIGN


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosil")
    sub = parser.add_subparsers(dest="command", required=True)
    report_cli.add_parser(sub)
    video_cli.add_parser(sub)
    return parser


def test_cli_report_from_a_sweep_dir_overwrites_only_its_own_files(
    sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    for _ in range(2):  # a second report into the same OUT replaces the first
        # 200 resamples per interval (not 2000): what is tested here is which files it writes.
        argv = ["report", str(sweep), "--out", str(out), "--no-render", "--bootstrap-reps", "200"]
        args = _parser().parse_args(argv)
        assert args.run(args) == 0
    assert (out / "mine.txt").read_text() == "keep me"
    assert (out / "index.html").is_file() and (out / f"{ROBOT}-sorted.png").is_file()
    assert "open" in capsys.readouterr().out
    data = json.loads((out / "report.json").read_text())
    assert len(data["runs"]) == len(METHODS) * len(SEEDS)


def test_a_figure_not_made_is_said_once_by_the_cli_and_warned_in_the_library(
    sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch
) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise ValueError("no axes today")

    monkeypatch.setattr(plots, "plot_order_scores", broken)
    argv = ["report", str(sweep), "--out", str(tmp_path / "cli"), "--no-render",
            "--bootstrap-reps", "100"]  # fmt: skip
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        args = _parser().parse_args(argv)
        assert args.run(args) == 0
    err = capsys.readouterr().err
    assert (
        err.count("no axes today") == 1
        and f"note: {ROBOT}: Design scores in the order met (paper Fig. 4)" in err
    )
    assert not [w for w in seen if "no axes today" in str(w.message)]
    with pytest.warns(RuntimeWarning, match=r"\(paper Fig\. 4\): not made.*no axes today"):
        report.build_report([sweep], tmp_path / "lib", strips=False, videos=False,
                            bootstrap_reps=50)  # fmt: skip


def test_cli_video_records_the_best_design_with_the_loader(
    sweep: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = []

    def loader(run_dir: Path, design_id: int) -> SinePolicy:
        calls.append(design_id)
        return sine_loader(run_dir, design_id)

    monkeypatch.setattr(results, "default_policy_loader", lambda: loader)
    run = sweep / f"{ROBOT}-cosil-s0"
    best = int(np.argmax(_recomputed(run)))
    args = _parser().parse_args(
        [
            "video",
            str(run),
            "--design",
            "best",
            "--out",
            str(tmp_path / "v.mp4"),
            "--steps",
            "4",
            "--size",
            "64x48",
        ]
    )
    assert args.run(args) == 0
    assert calls == [best] and (tmp_path / "v.mp4").stat().st_size > 0
    with pytest.raises(ValueError, match="has designs"):
        results.resolve_design(results.load_run(run), "99")


def test_cli_video_uses_cosil_coadapt_policy_io(
    sweep: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import cosil.runs.policy_io as policy_io

    calls = []

    def load_policy(run_dir: Path, design_id: int) -> SinePolicy:
        calls.append((Path(run_dir), design_id))
        return sine_loader(Path(run_dir), design_id)

    monkeypatch.setattr(policy_io, "load_policy", load_policy)
    run = sweep / f"{ROBOT}-cosil-s1"
    args = _parser().parse_args(
        [
            "video",
            str(run),
            "--design",
            "last",
            "--out",
            str(tmp_path / "v.mp4"),
            "--steps",
            "3",
            "--size",
            "64x48",
        ]
    )
    assert args.run(args) == 0
    assert calls == [(run, DESIGNS[1] - 1)]


def test_cli_outputs_default_to_files_named_after_the_run(
    sweep: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without --out: ``RUN-designID.mp4``, ``RUN-report`` (``report`` for several
    directories) and ``ROBOT.png``, in the current directory."""
    monkeypatch.setattr(results, "default_policy_loader", lambda: sine_loader)
    monkeypatch.chdir(tmp_path)
    run = sweep / f"{ROBOT}-cosil-s0"
    best = int(np.argmax(_recomputed(run)))
    args = _parser().parse_args(["video", str(run), "--steps", "3", "--size", "64x48"])
    assert args.run(args) == 0
    assert (tmp_path / f"{run.name}-design{best}.mp4").stat().st_size > 0
    for dirs, name in [([str(run)], f"{run.name}-report"), ([str(run), str(sweep)], "report")]:
        args = _parser().parse_args(["report", *dirs, "--no-render", "--bootstrap-reps", "200"])
        assert args.run(args) == 0
        assert (tmp_path / name / "index.html").is_file()
    parser = argparse.ArgumentParser(prog="cosil")
    render_cli.add_parser(parser.add_subparsers(), [ROBOT])
    args = parser.parse_args(["render", ROBOT, "--width", "32", "--height", "32"])
    assert args.run(args) == 0 and (tmp_path / f"{ROBOT}.png").stat().st_size > 0
