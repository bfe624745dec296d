"""Across-seed summaries a reviewer accepts: IQM with bootstrap CIs, probability of improvement
over Co-Adaptation, and the return drop at a design change (paper Fig. 7b).

Pure functions of :class:`~cosil.analysis.results.RunData` returning JSON-able dicts (they go
into ``report.json`` as they are); each estimate is an :mod:`~cosil.analysis.intervals` dict.

* A run's **best** score is its highest design score (bootstrap designs counted unless
  ``include_bootstrap`` is off), its **mean** score the mean over its optimised (non-bootstrap)
  designs (``None`` without one), its **final** score the score of its last finished design:
  the typical design beside the luckiest one.
* The **design-change drop**: for each change from design d to d+1 where d+1 is not a
  bootstrap design, the mean env return of the first k episodes on d+1 against the mean of
  the last k on d, as ``difference`` (new - old) and ``ratio`` (new / old; ``None`` where the
  old mean is <= 0, as a ratio of returns of different sign means nothing). k is
  ``drop_episodes`` (default :data:`DROP_EPISODES`), lowered to a run's fewest episodes per
  finished design when it has fewer, and a change with fewer than k episodes on either side is
  skipped. Each run's changes are averaged, then the runs' averages across seeds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cosil.analysis import intervals
from cosil.analysis.results import DesignRecord, RunData
from cosil.analysis.style import method_color, ordered_methods

__all__ = [
    "BASELINE",
    "DROP_EPISODES",
    "KINDS",
    "design_drop",
    "run_design_drop",
    "per_seed_scores",
    "run_scores",
    "score_intervals",
]

BASELINE = "coadapt"  #: the method every other is compared with (Co-Adaptation, r_RL only)
DROP_EPISODES = 5  #: k, episodes each side of a design change

RunsByMethod = Mapping[str, Sequence[RunData]]
KINDS = ("best", "mean", "final")  #: the scores of a run every table gives


def _designs(run: RunData, include_bootstrap: bool) -> list[DesignRecord]:
    return [d for d in run.designs if include_bootstrap or d.phase != "bootstrap"]


def run_scores(run: RunData, include_bootstrap: bool = True) -> dict[str, float | None]:
    """The run's ``best``, ``mean`` (over its optimised designs) and ``final`` design score;
    ``None`` where it has no such design."""
    counted = _designs(run, include_bootstrap)
    optimised = [d.score for d in run.designs if d.phase != "bootstrap"]
    return {
        "best": max(d.score for d in counted) if counted else None,
        "mean": float(np.mean(optimised)) if optimised else None,
        "final": run.designs[-1].score if run.designs else None,
    }


def _known(values: Sequence[float | None]) -> list[float]:
    return [v for v in values if v is not None]


def score_intervals(
    runs_by_method: RunsByMethod,
    *,
    include_bootstrap: bool = True,
    reps: int = intervals.DEFAULT_REPS,
    seed: int = 0,
    baseline: str = BASELINE,
) -> dict[str, Any]:
    """Per method: IQM of the best, the mean and the final design score per run (see
    :func:`run_scores`), each with its 95% CI; per method but ``baseline``: P(method >
    baseline) for each, with its 95% CI."""
    per_method: dict[str, dict[str, Any]] = {}
    for method in ordered_methods(list(runs_by_method)):
        runs = [r for r in runs_by_method[method] if _designs(r, include_bootstrap)]
        if not runs:
            continue
        scores = [run_scores(r, include_bootstrap) for r in runs]
        entry = {
            "color": method_color(method),
            "seeds": [r.seed for r in runs],
            "runs": [str(r.path) for r in runs],
        }
        for kind in KINDS:
            values = [s[kind] for s in scores]
            entry[f"{kind}_per_run"] = values
            entry[f"{kind}_iqm"] = intervals.iqm(_known(values), reps=reps, seed=seed)
        per_method[method] = entry
    improvement: dict[str, dict[str, Any]] = {}
    base = per_method.get(baseline)
    for method, entry in per_method.items():
        if base is None or method == baseline:
            continue
        improvement[method] = {
            kind: intervals.probability_of_improvement(
                _known(entry[f"{kind}_per_run"]),
                _known(base[f"{kind}_per_run"]),
                reps=reps,
                seed=seed,
            )  # fmt: skip
            for kind in KINDS
        }
    return {
        "reps": reps,
        "confidence": intervals.CONFIDENCE,
        "seed": seed,
        "include_bootstrap": include_bootstrap,
        "baseline": baseline if base is not None else None,
        "methods": per_method,
        "improvement": improvement,
    }


def per_seed_scores(intervals: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`score_intervals`' scores as a table: one row per method and kind (best, mean,
    final), one column per seed (the seeds of every method, ``None`` where a method lacks one;
    of two runs of one method and seed, the later one's)."""
    seeds = sorted({s for e in intervals["methods"].values() for s in e["seeds"]}, key=str)
    rows = []
    for method, e in intervals["methods"].items():
        by_seed = {kind: dict(zip(e["seeds"], e[f"{kind}_per_run"], strict=True)) for kind in KINDS}
        for kind in KINDS:
            values = [by_seed[kind].get(s) for s in seeds]
            known = _known(values)
            rows.append({"method": method, "color": e["color"], "kind": kind, "values": values,
                         "mean": float(np.mean(known)) if known else None})  # fmt: skip
    return {"seeds": seeds, "rows": rows}


def _returns_by_design(run: RunData) -> dict[int, np.ndarray]:
    order = np.argsort(run.episode, kind="stable")
    ids, returns = run.design_id[order], run.env_return[order]
    return {d.design_id: returns[ids == d.design_id] for d in run.designs}


def run_design_drop(run: RunData, k: int = DROP_EPISODES) -> dict[str, Any]:
    """One run's design changes (``changes``) and their means (``None`` without any): the mean
    difference, and ``mean_ratio``, the ratio of the mean returns after and before a change."""
    if k < 1:
        raise ValueError(f"drop_episodes = {k!r}; allowed: >= 1")
    returns = _returns_by_design(run)
    counts = [len(v) for v in returns.values() if len(v)]
    k_run = min([k, *counts])
    changes = []
    for old, new in zip(run.designs, run.designs[1:], strict=False):
        before, after = returns[old.design_id], returns[new.design_id]
        if new.phase == "bootstrap" or len(before) < k_run or len(after) < k_run:
            continue
        prev, first = float(before[-k_run:].mean()), float(after[:k_run].mean())
        changes.append(
            {
                "from": old.design_id,
                "to": new.design_id,
                "prev_mean": prev,
                "new_mean": first,
                "difference": first - prev,
                "ratio": first / prev if prev > 0 else None,
            }
        )
    diffs = [c["difference"] for c in changes]
    # The run's ratio is of its means (new over old, every change), not a mean of ratios: one
    # change from a return near 0 would outweigh the rest and contradict the difference.
    before = sum(c["prev_mean"] for c in changes)
    ratio = sum(c["new_mean"] for c in changes) / before if changes and before > 0 else None
    return {
        "run": str(run.path),
        "seed": run.seed,
        "k": k_run,
        "changes": changes,
        "mean_difference": float(np.mean(diffs)) if diffs else None,
        "mean_ratio": ratio,
    }


def design_drop(
    runs_by_method: RunsByMethod,
    *,
    k: int = DROP_EPISODES,
    reps: int = intervals.DEFAULT_REPS,
    seed: int = 0,
) -> dict[str, Any]:
    """Per method: each run's :func:`run_design_drop` and the mean over runs of their mean
    difference and mean ratio, each with its 95% bootstrap CI."""
    out: dict[str, Any] = {"k": k, "reps": reps, "confidence": intervals.CONFIDENCE, "methods": {}}
    for method in ordered_methods(list(runs_by_method)):
        per_run = [run_design_drop(r, k) for r in runs_by_method[method]]
        per_run = [p for p in per_run if p["changes"]]
        if not per_run:
            continue
        diffs = [p["mean_difference"] for p in per_run]
        ratios = [p["mean_ratio"] for p in per_run if p["mean_ratio"] is not None]
        out["methods"][method] = {
            "color": method_color(method),
            "per_run": per_run,
            "n_changes": sum(len(p["changes"]) for p in per_run),
            "difference": intervals.mean_interval(diffs, reps=reps, seed=seed),
            "ratio": intervals.mean_interval(ratios, reps=reps, seed=seed),
        }
    return out
