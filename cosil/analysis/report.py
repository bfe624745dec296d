"""``cosil report`` and ``cosil video``: the pictures researchers judge co-design by.

``build_report(dirs, out)`` reads run directories (or sweep directories holding them), groups
them by robot and method and writes into ``out``:

==============================  ==================================================================
``<task>-sorted.png``           paper Fig. 1: design scores sorted worst to best, mean +- std
``<task>-order.png``            paper Fig. 4: design scores in the order met, against episodes
``<task>-design-params.png``    paper Fig. 5: each design parameter over the run, bounds dashed
``<task>-returns.png``          episode return against episodes, design changes marked
``<task>-intervals.png``        IQM of best / mean / final design scores, 95% CIs, P(X > baseline)
``<task>-paired.png``           per-seed paired differences to Co-Adaptation (shared bootstrap), CIs
``<task>-surrogate-rank.png``   Spearman correlation of Eq. 14's value and the realised scores
``<task>-design-drop.png``      return change at a design change (paper Fig. 7b), 95% CIs
``<task>-diagnostics.png``      Q_RL / Q_IL, imitation return, demo set D (``diagnostics.csv``)
``<task>-<method>-strip.png``   Figs. 8-10: the designs one run evolved, rendered at one scale
``<task>-<method>-best.mp4``    the best design's policy walking (``.gif`` if MP4 fails)
``report.json``                 every plotted number, the table and the notes
``index.html``                  all of the above, offline-readable, images beside it
==============================  ==================================================================

``<task>`` is the robot, or ``robot-E<episodes_per_design>-T<max_episode_steps>`` when runs of
one robot differ in those (the paper's Humanoid-300 and Humanoid-1000 are separate tasks).

Beside them the page gives each method's settings (and what differs between methods), the cosil
version and commit that made the runs and the report, links to each run's ``config.json`` and
``log.txt``, and the ``cosil export`` command of each best design. An across-seed section with
nothing to show (one seed, nothing to pair with) is left out with a one-line reason.

The five statistics figures are also written as ``.svg`` beside the PNG. Their numbers, and
the design-exploration table, come from :mod:`~cosil.analysis.summary`,
:mod:`~cosil.analysis.paired` and :mod:`~cosil.analysis.exploration` (``bootstrap_reps``
resamples per 95% interval, seeded by ``stats_seed``; ``drop_episodes`` episodes each side of
a design change; ``paired_reference``: the method paired differences are taken to).

Scores are recomputed from ``metrics.csv`` with :func:`cosil.coadapt.score.design_score`
(the run's ``score_top_fraction``) for every design that has a ``designs.jsonl`` record, i.e.
every finished design; a design still being trained is left out. A figure that cannot be made
(no GL for rendering, no policy loader, no checkpoint) is replaced by a note saying why, and the
rest of the report is still written; a full disk is no such figure: the report fails with one
error. Only the files named above are (over)written in ``out``, and only once all of them are
written (into a hidden folder in ``out``, :mod:`~cosil.analysis.report_stage`): a report cut
short leaves the one already there as it was.

This module only orchestrates: :mod:`~cosil.analysis.results` reads the runs,
:mod:`~cosil.analysis.stats` computes the numbers, :mod:`~cosil.analysis.plots` draws them and
:mod:`~cosil.analysis.page` renders ``templates/report.html``; :mod:`~cosil.analysis.section`
collects a task's part and renders its strips and videos.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosil.analysis import interval_plots, plots, summary
from cosil.analysis.diagnostics import has_diagnostics
from cosil.analysis.discovery import load_runs
from cosil.analysis.exploration import exploration
from cosil.analysis.intervals import DEFAULT_REPS
from cosil.analysis.page import render_page
from cosil.analysis.paired import paired_differences
from cosil.analysis.provenance import (
    group_settings,
    report_version,
    run_links,
    run_versions,
    short_names,
    version_summary,
)
from cosil.analysis.report_stage import staged
from cosil.analysis.results import (
    PolicyLoader,
    RunData,
    Task,
    design_bounds,
    group_runs,
    robot_space,
)
from cosil.analysis.section import Media, Options, Section, add_strip, add_video
from cosil.analysis.stats import (
    best_design,
    best_table,
    run_row,
    runs_with_designs,
    runs_with_episodes,
    unfinished_note,
)
from cosil.analysis.style import colours_for, method_label, ordered_methods
from cosil.analysis.surrogate_rank import has_values, rank_correlation
from cosil.runs.atomic import atomic_write_text

__all__ = ["Report", "build_report"]


@dataclasses.dataclass
class Report:
    """What ``build_report`` wrote: the index, every file, the data and the notes."""

    out: Path
    index: Path
    files: list[Path]
    data: dict[str, Any]
    notes: list[str]


def build_report(
    dirs: Sequence[str | Path],
    out: str | Path,
    *,
    include_bootstrap: bool = True,
    strips: bool = True,
    videos: bool = True,
    max_strip_designs: int = 10,
    tile: tuple[int, int] = (640, 360),
    video_steps: int | None = None,
    video_size: tuple[int, int] = (640, 360),
    policy_loader: PolicyLoader | None = None,
    bootstrap_reps: int = DEFAULT_REPS,
    drop_episodes: int = summary.DROP_EPISODES,
    stats_seed: int = 0,
    paired_reference: str = summary.BASELINE,
) -> Report:
    """Read ``dirs`` (run or sweep directories) and write the report into ``out``.

    ``policy_loader(run_dir, design_id) -> policy`` defaults to
    ``cosil.runs.policy_io.load_policy``. ``bootstrap_reps`` (default 2000) is the number of
    bootstrap resamples per 95% interval, ``stats_seed`` seeds them, ``drop_episodes`` (k,
    default 5) the episodes each side of a design change, ``paired_reference`` the method the
    paired differences are taken to (default Co-Adaptation). Raises ``ValueError`` for bad input
    before writing anything.
    """
    _check_counts(
        max_strip_designs=max_strip_designs,
        bootstrap_reps=bootstrap_reps,
        drop_episodes=drop_episodes,
    )
    out = _checked_out(out)
    runs, skipped = load_runs(dirs)
    out.parent.mkdir(parents=True, exist_ok=True)
    opts = Options(
        include_bootstrap, strips, videos, max_strip_designs, tile, video_steps, video_size,
        bootstrap_reps, drop_episodes, stats_seed, paired_reference,
    )  # fmt: skip
    media = Media(policy_loader)
    data = _report_data(runs, include_bootstrap)
    notes = skipped + [f"{r.path}: {n}" for r in runs for n in r.notes]
    names: list[str] = []
    tasks = group_runs(runs)
    # Written into a stage inside out, moved into place once whole: a report cut short (a full
    # disk) leaves the one already there as it was (staged refuses a link planted as out).
    reported = [m for task in tasks for m in task.runs_by_method]  # variants by their names
    with staged(out) as stage, colours_for(reported):
        for task in tasks:
            section = _task_section(task, stage, out, opts, media)
            data["tasks"][task.label] = section.data
            names += [p.name for p in section.files]
            notes += _task_notes(task.label, section.data)
        data["notes"] = notes
        atomic_write_text(
            stage / "report.json", json.dumps(data, indent=1, default=_jsonable) + "\n"
        )
        atomic_write_text(stage / "index.html", render_page(data, tasks))
    files = [out / name for name in [*names, "report.json", "index.html"]]
    return Report(out=out, index=out / "index.html", files=files, data=data, notes=notes)


def _checked_out(out: str | Path) -> Path:
    out = Path(out)
    if out.is_symlink():
        raise ValueError(f"--out {out} is a symbolic link; cosil never writes through links")
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    return out


def _report_data(runs: Sequence[RunData], include_bootstrap: bool) -> dict[str, Any]:
    """report.json's header: when and by which cosil, of which runs; the tasks go in later."""
    stamp = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return {
        "generated": stamp,
        "runs": [str(r.path) for r in runs],
        "tasks": {},
        "cosil": report_version(),
        "include_bootstrap": include_bootstrap,
        "score_top_fractions": sorted({r.top_fraction for r in runs}),
    }


def _check_counts(**counts: int) -> None:
    for name, value in counts.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} = {value!r}; allowed: an integer >= 1")


def _task_section(task: Task, stage: Path, out: Path, opts: Options, media: Media) -> Section:
    """One task's figures, strips, videos and tables (``report.json``'s ``tasks[label]``),
    written into ``stage``, linking to the runs' files from ``out``."""
    names, bounds, default, space_note = robot_space(task.robot, design_bounds(task))
    tdata: dict[str, Any] = {"robot": task.robot, "figures": {}, "notes": [], "items": []}
    section = Section(stage, task.slug, tdata)
    notes = [space_note, unfinished_note(task)]
    section.data["notes"] += [n for n in notes if n]
    scored = runs_with_designs(task.runs_by_method)
    if scored:
        _score_figures(section, task.label, scored, opts.include_bootstrap, names, bounds, default)
    else:
        section.data["notes"].append("no run of this task has a finished design yet")
    with_rows = runs_with_episodes(task.runs_by_method)
    if with_rows:
        title = "Episode return, design changes marked"
        section.figure("returns", title, plots.plot_episode_returns, task.label, with_rows)
    _statistics(section, task.label, scored, opts, names, bounds)
    if has_diagnostics(with_rows):
        title = "Learner diagnostics: Q_RL / Q_IL, imitation return, demonstration set"
        section.figure("diagnostics", title, interval_plots.plot_diagnostics, task.label, with_rows)
    for method in ordered_methods(list(scored)):
        found = best_design(scored[method], opts.include_bootstrap)
        if found is None:  # bootstrap designs only, and those are left out
            continue
        run, best = found
        # Figs. 8-10: the run holding the method's best design (the paper: a random seed).
        if opts.strips:
            add_strip(section, task, method, run, opts, media)
        if opts.videos:
            add_video(section, task, method, run, best, opts, media)
    section.data["table"] = best_table(task, names, opts.include_bootstrap)
    _runs_and_settings(section, task, out)
    return section


def _runs_and_settings(section: Section, task: Task, out: Path) -> None:
    """The runs table (short names, links to their files from ``out``, the cosil that made
    them) and the settings of each method."""
    runs = [r for rs in task.runs_by_method.values() for r in rs]
    short = short_names([r.path for r in runs])
    section.data["runs"] = [
        run_row(r) | {"name": short[str(r.path)], "links": run_links(r, out),
                      "versions": run_versions(r)}
        for r in runs
    ]  # fmt: skip
    section.data["versions"] = version_summary(section.data["runs"])
    section.data["settings"] = group_settings(task)


def _score_figures(
    section: Section,
    label: str,
    scored: Mapping[str, Sequence[RunData]],
    include_bootstrap: bool,
    names: list[str] | None,
    bounds: tuple | None,
    default: list[float] | None,
) -> None:
    """Paper Figs. 1, 4 and 5 of the runs with finished designs."""
    boot = {"include_bootstrap": include_bootstrap}
    title = "Design scores sorted worst to best (paper Fig. 1)"
    section.figure("sorted", title, plots.plot_sorted_scores, label, scored, **boot)
    title = "Design scores in the order met (paper Fig. 4)"
    section.figure("order", title, plots.plot_order_scores, label, scored, **boot)
    title = "Design parameters over the run (paper Fig. 5)"
    section.figure(
        "design-params", title, plots.plot_design_parameters, label, scored,
        names=names, bounds=bounds, default=default,
    )  # fmt: skip


def _statistics(
    section: Section,
    label: str,
    scored: Mapping[str, Sequence[RunData]],
    opts: Options,
    names: list[str] | None,
    bounds: tuple | None,
) -> None:
    """IQM / probability of improvement, paired differences, the design-change drop and design
    exploration: each a report.json entry (``score_intervals``, ``paired``, ``design_drop``,
    ``exploration``), all but the last also a figure."""
    reps, seed = opts.bootstrap_reps, opts.stats_seed
    intervals = summary.score_intervals(
        scored, include_bootstrap=opts.include_bootstrap, reps=reps, seed=seed
    )
    drop = summary.design_drop(scored, k=opts.drop_episodes, reps=reps, seed=seed)
    paired = paired_differences(
        scored, reference=opts.paired_reference, include_bootstrap=opts.include_bootstrap,
        reps=reps, seed=seed,
    )  # fmt: skip
    section.data["score_intervals"] = intervals
    section.data["per_seed"] = summary.per_seed_scores(intervals)
    section.data["paired"] = paired
    section.data["design_drop"] = drop
    section.data["exploration"] = exploration(scored, bounds, names)
    left_out = section.data["left_out"] = _left_out(intervals, paired)
    if intervals["methods"] and "intervals" not in left_out:
        title = "IQM of design scores across seeds, 95% CIs, probability of improvement"
        section.figure("intervals", title, interval_plots.plot_score_intervals, label, intervals)
    if "paired" not in left_out:
        title = f"Paired by seed: differences to {method_label(paired['reference'])}, 95% CIs"
        section.figure("paired", title, interval_plots.plot_paired, label, paired)
    rank = section.data["surrogate_rank"] = rank_correlation(scored)
    title = "Does the surrogate rank designs as training did? (surrogate_rank_corr)"
    if has_values(rank):
        section.figure("surrogate-rank", title, interval_plots.plot_surrogate_rank, label, rank)
    elif rank["methods"]:  # said beside its table: a short run, not a figure that failed
        left_out["surrogate-rank"] = "No figure: no design choice had 3 trained designs to rank."
    if drop["methods"]:
        title = "Return at a design change (paper Fig. 7b), 95% CIs"
        section.figure("design-drop", title, interval_plots.plot_design_drop, label, drop)


def _left_out(intervals: Mapping[str, Any], paired: Mapping[str, Any]) -> dict[str, str]:
    """The across-seed sections with nothing to show, each with the one-line reason."""
    out = {}
    if intervals["methods"] and max(len(e["seeds"]) for e in intervals["methods"].values()) < 2:
        out["intervals"] = (
            "Across seeds (IQM, probability of improvement): left out, every method has one "
            "seed here and an interval needs two."
        )
    if not any(e["n"] for e in paired["comparisons"].values()):
        ref = method_label(paired["reference"])
        if paired["reference"] not in intervals["methods"]:
            why = f"no {ref} run here to pair with"
        elif not paired["comparisons"]:
            why = f"no method but {ref} here"
        else:
            why = f"no run of another method has the seed of a {ref} run"
        out["paired"] = f"Paired by seed: left out, {why}."
    return out


def _task_notes(label: str, tdata: Mapping[str, Any]) -> list[str]:
    """The task's notes, then its items' notes not already among them, prefixed by its label."""
    return [f"{label}: {n}" for n in tdata["notes"]] + [
        f"{label}: {it['text']}"
        for it in tdata["items"]
        if it["kind"] == "note" and it["text"] not in tdata["notes"]
    ]


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(f"{type(v).__name__} is not JSON-serialisable")
