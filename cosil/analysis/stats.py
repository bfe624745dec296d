"""The report's numbers: every plotted series, the best-design table and the runs table.

Pure functions of :class:`~cosil.analysis.results.RunData`, returning plain JSON-able dicts
(they go into ``report.json`` as they are). Across seeds, series are aligned by position (rank,
design index or episode index) and truncated to the shortest seed, so every mean is over the
same seeds; the longest seed's length is kept as ``truncated_from``. Bands are mean +- the
population standard deviation (ddof 0) across seeds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cosil.analysis.results import DesignRecord, RunData, Task
from cosil.analysis.runfiles import expert_summary
from cosil.analysis.style import method_color, ordered_methods

__all__ = [
    "RunsByMethod",
    "across_seeds",
    "best_design",
    "best_table",
    "design_dim",
    "design_parameters",
    "design_row",
    "env_steps",
    "episode_returns",
    "order_scores",
    "run_row",
    "runs_with_designs",
    "runs_with_episodes",
    "seed_stack",
    "sorted_scores",
    "strip_indices",
    "unfinished_note",
]

RunsByMethod = Mapping[str, Sequence[RunData]]


def runs_with_designs(runs_by_method: RunsByMethod) -> dict[str, list[RunData]]:
    """The runs with a finished design, by method; methods with none left out."""
    kept = {m: [r for r in rs if r.designs] for m, rs in runs_by_method.items()}
    return {m: rs for m, rs in kept.items() if rs}


def runs_with_episodes(runs_by_method: RunsByMethod) -> dict[str, list[RunData]]:
    """The runs with an episode in metrics.csv, by method; methods with none left out."""
    kept = {m: [r for r in rs if r.n_episodes] for m, rs in runs_by_method.items()}
    return {m: rs for m, rs in kept.items() if rs}


def across_seeds(
    method: str, runs: Sequence[RunData], rows: Sequence[Sequence[float]], **extra: Any
) -> dict[str, Any] | None:
    """Mean and std by position of each run's ``rows`` (empty rows left out), or ``None``."""
    keep = [(r, list(row)) for r, row in zip(runs, rows, strict=True) if row]
    if not keep:
        return None
    n = min(len(row) for _, row in keep)
    stack = np.array([row[:n] for _, row in keep], dtype=np.float64).reshape(len(keep), n)
    return {
        "color": method_color(method),
        "seeds": [r.seed for r, _ in keep],
        "runs": [str(r.path) for r, _ in keep],
        "per_seed": [row for _, row in keep],
        "mean": stack.mean(axis=0).tolist(),
        "std": stack.std(axis=0).tolist(),
        "truncated_from": max(len(row) for _, row in keep),
        **extra,
    }


def _designs(run: RunData, include_bootstrap: bool) -> list[DesignRecord]:
    return [d for d in run.designs if include_bootstrap or d.phase != "bootstrap"]


def sorted_scores(
    task: str, runs_by_method: RunsByMethod, *, include_bootstrap: bool = True
) -> dict[str, Any]:
    """Fig. 1: each seed's design scores sorted worst to best, aligned by ``rank``."""
    data: dict[str, Any] = {"task": task, "include_bootstrap": include_bootstrap, "methods": {}}
    for method in ordered_methods(list(runs_by_method)):
        runs = runs_by_method[method]
        rows = [sorted(d.score for d in _designs(r, include_bootstrap)) for r in runs]
        entry = across_seeds(method, runs, rows)
        if entry is not None:
            entry["rank"] = list(range(1, len(entry["mean"]) + 1))
            data["methods"][method] = entry
    return data


def order_scores(
    task: str, runs_by_method: RunsByMethod, *, include_bootstrap: bool = True
) -> dict[str, Any]:
    """Fig. 4: design scores in the order met, by design index, with the mean over seeds of
    the cumulative ``episodes`` at which each design finished."""
    data: dict[str, Any] = {"task": task, "include_bootstrap": include_bootstrap, "methods": {}}
    for method in ordered_methods(list(runs_by_method)):
        runs = runs_by_method[method]
        designs = [_designs(r, include_bootstrap) for r in runs]
        entry = across_seeds(method, runs, [[d.score for d in ds] for ds in designs])
        if entry is None:
            continue
        n = len(entry["mean"])
        ends = np.array([[d.end_episode for d in ds][:n] for ds in designs if ds], dtype=float)
        entry["episodes"] = ends.mean(axis=0).tolist()
        entry["design_ids"] = [[d.design_id for d in ds] for ds in designs if ds]
        data["methods"][method] = entry
    return data


def design_dim(runs_by_method: RunsByMethod) -> int:
    """The design vectors' length; raises ``ValueError`` if the runs' designs differ in it."""
    dims = {len(d.design) for runs in runs_by_method.values() for r in runs for d in r.designs}
    if len(dims) != 1:
        raise ValueError(f"design vectors of different lengths {sorted(dims)}")
    return dims.pop()


def design_parameters(
    task: str,
    runs_by_method: RunsByMethod,
    *,
    names: Sequence[str] | None = None,
    bounds: tuple[Sequence[float], Sequence[float]] | None = None,
) -> dict[str, Any]:
    """Fig. 5: each design parameter by design index (``mean``: designs x params,
    ``per_seed``: seeds x designs x params) against the mean cumulative ``episodes``."""
    try:
        dim = design_dim(runs_by_method)
    except ValueError as exc:
        raise ValueError(f"{task}: {exc}") from None
    data: dict[str, Any] = {
        "task": task,
        "names": list(names) if names is not None else [f"xi[{i}]" for i in range(dim)],
        "low": None if bounds is None else [float(v) for v in bounds[0]],
        "high": None if bounds is None else [float(v) for v in bounds[1]],
        "methods": {},
    }
    for method in ordered_methods(list(runs_by_method)):
        runs = [r for r in runs_by_method[method] if r.designs]
        if not runs:
            continue
        n = min(len(r.designs) for r in runs)
        per_seed = np.array([[d.design for d in r.designs[:n]] for r in runs], dtype=float)
        ends = np.array([[d.end_episode for d in r.designs[:n]] for r in runs], dtype=float)
        data["methods"][method] = {
            "color": method_color(method),
            "seeds": [r.seed for r in runs],
            "episodes": ends.mean(axis=0).tolist(),
            "mean": per_seed.mean(axis=0).tolist(),
            "std": per_seed.std(axis=0).tolist(),
            "per_seed": per_seed.tolist(),
            "truncated_from": max(len(r.designs) for r in runs),
        }
    return data


def episode_returns(task: str, runs_by_method: RunsByMethod) -> dict[str, Any]:
    """Episode return by episode index, and the episode counts at which a design changed."""
    changes: set[int] = set()
    data: dict[str, Any] = {"task": task, "methods": {}}
    for method in ordered_methods(list(runs_by_method)):
        runs = runs_by_method[method]
        rows = [r.env_return[np.argsort(r.episode, kind="stable")].tolist() for r in runs]
        entry = across_seeds(method, runs, rows)
        if entry is None:
            continue
        entry["episodes"] = list(range(1, len(entry["mean"]) + 1))
        data["methods"][method] = entry
        for r in runs:
            changes.update(d.end_episode for d in r.designs[:-1])
    data["design_changes"] = sorted(changes)
    return data


def env_steps(runs_by_method: RunsByMethod) -> list[float]:
    """Mean cumulative env steps after each episode: ``[k - 1]`` sums, over episodes 1..k, the
    mean length of episode j over the runs that have one (so it only grows)."""
    lengths = [
        r.episode_length[np.argsort(r.episode, kind="stable")].astype(np.float64)
        for rs in runs_by_method.values()
        for r in rs
    ]
    n = max((len(x) for x in lengths), default=0)
    if n == 0:
        return []
    padded = np.full((len(lengths), n), np.nan)
    for i, x in enumerate(lengths):
        padded[i, : len(x)] = x
    return np.cumsum(np.nanmean(padded, axis=0)).tolist()


def strip_indices(n: int, k: int = 10) -> list[int]:
    """At most ``k`` indices of ``n`` items, evenly spread, first and last included."""
    if n <= k:
        return list(range(n))
    return sorted({int(round(i)) for i in np.linspace(0, n - 1, k)})


def seed_stack(entry: Mapping[str, Any]) -> NDArray[np.float64]:
    """An ``across_seeds`` entry's per-seed rows truncated to its mean (seeds x n)."""
    n = len(entry["mean"])
    return np.array([row[:n] for row in entry["per_seed"]], dtype=np.float64)


def best_design(
    runs: Sequence[RunData], include_bootstrap: bool = True
) -> tuple[RunData, DesignRecord] | None:
    """The run holding the highest-scoring design, and that design (first on ties); without
    ``include_bootstrap``, among the optimised designs only."""
    best = [(r, b) for r in runs if (b := _best_of(r, include_bootstrap)) is not None]
    return max(best, key=lambda rd: rd[1].score) if best else None


def _best_of(run: RunData, include_bootstrap: bool) -> DesignRecord | None:
    designs = _designs(run, include_bootstrap)
    return max(designs, key=lambda d: d.score) if designs else None


def best_table(
    task: Task, names: Sequence[str] | None, include_bootstrap: bool = True
) -> list[dict[str, Any]]:
    """One row per method with a finished design: its best design, where and when it was met
    (the same designs counted as everywhere on the page: see ``include_bootstrap``)."""
    rows = []
    for method in ordered_methods(list(task.runs_by_method)):
        runs = task.runs_by_method[method]
        found = best_design(runs, include_bootstrap)
        if found is None:
            continue
        run, d = found
        per_seed = [b.score for r in runs if (b := _best_of(r, include_bootstrap)) is not None]
        labels = (
            names
            if names is not None and len(names) == len(d.design)
            else [f"xi[{i}]" for i in range(len(d.design))]
        )
        rows.append(
            {
                "method": method,
                "color": method_color(method),
                "seeds": [r.seed for r in runs],
                "best_score": d.score,
                "best_per_seed_mean": float(np.mean(per_seed)),
                "best_per_seed_std": float(np.std(per_seed)),
                "seed": run.seed,
                "run": str(run.path),
                "design_id": d.design_id,
                "design": dict(zip(labels, d.design, strict=True)),
                "episodes_to_best": d.end_episode,
                "episodes_total": run.n_episodes,
                # An adopted bootstrap design was trained before the run began: no time of its.
                "best_adopted": (adopted := d.phase == "bootstrap" and run.adopted_episodes > 0),
                "wall_time_to_best": (
                    run.elapsed(d.wall_time) if d.wall_time and not adopted else None
                ),
                "wall_time_total": run.elapsed(),
                "surrogate": d.surrogate,
            }
        )
    return rows


def unfinished_note(task: Task) -> str | None:
    """A note naming the runs that have not completed: their latest design counts as final."""
    runs = [r for rs in task.runs_by_method.values() for r in rs if r.status != "completed"]
    if not runs:
        return None
    named = ", ".join(
        f"{r.path.name} ({r.status or 'no status'}, {len(r.designs)} design"
        f"{'s' * (len(r.designs) != 1)})"
        for r in runs
    )
    n = len(runs)
    return f"{n} run{'s' * (n != 1)} not completed: {named}; the latest design counts as final"


def run_row(r: RunData) -> dict[str, Any]:
    """One run's line of the runs table."""
    return {
        "run": str(r.path),
        "method": r.reported_method,
        "seed": r.seed,
        "status": r.status,
        "preset": r.config.get("preset"),
        "designs": len(r.designs),
        "episodes": r.n_episodes,
        "unstable": int(r.unstable.sum()),
        "wall_time": r.elapsed(),
        "adopted_episodes": r.adopted_episodes,
        "notes": list(r.notes),
        **expert_summary(r.expert),
        "diagnostics": r.diagnostics is not None,
        "design_rows": [design_row(d) for d in r.designs],
    }


def design_row(d: DesignRecord) -> dict[str, Any]:
    """One design's line of a run's design table; ``surrogate`` only if the run logged it."""
    return {
        "design_id": d.design_id,
        "phase": d.phase,
        "score": d.score,
        "episodes": d.episodes,
        "design": list(d.design),
        "surrogate": d.surrogate,
    }
