"""Does the design search's surrogate rank designs as training did? ``surrogate_rank_corr``.

At each design choice the run evaluates Eq. 14's surrogate on every design trained so far and
logs, in the chosen design's ``surrogate`` record of ``designs.jsonl``, Spearman's correlation
of those values with the designs' realised scores (``surrogate_rank_corr``; null with fewer
than 3 designs or constant values) and how many designs it rests on (``surrogate_rank_n``).
Runs older than these keys have none and are left out of this section only.

Per method: each run's correlations by optimised design (in the order chosen; ``None`` where
null), their mean over seeds by position (over the seeds with a value there), and each run's
mean over its designs with the mean of those over seeds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cosil.analysis.results import RunData
from cosil.analysis.style import method_color, ordered_methods

__all__ = ["KEY", "MEANING", "has_values", "rank_correlation"]

KEY = "surrogate_rank_corr"
N_KEY = "surrogate_rank_n"
MEANING = (
    "Spearman correlation, at each design choice, of Eq. 14's surrogate value and the realised "
    "score over every design trained so far: above 0 the surrogate ranks designs as their "
    "training did, 0 is no better than chance, below 0 the wrong way round."
)


def _run_series(run: RunData) -> tuple[list[float | None], list[int | None]] | None:
    """The run's correlations and design counts by optimised design, or ``None`` if it logged
    none (an older run)."""
    records = [d.surrogate or {} for d in run.designs if d.phase != "bootstrap"]
    if not any(KEY in r or N_KEY in r for r in records):
        return None
    corr = [r.get(KEY) for r in records]
    counts = [None if r.get(N_KEY) is None else int(r[N_KEY]) for r in records]
    return corr, counts


def _mean(values: Sequence[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return float(np.mean(kept)) if kept else None


def rank_correlation(runs_by_method: Mapping[str, Sequence[RunData]]) -> dict[str, Any]:
    """Per method with a run that logged the keys: ``per_seed`` series, ``mean`` by design,
    ``run_means`` and their ``mean`` (see the module docstring)."""
    out: dict[str, Any] = {"key": KEY, "meaning": MEANING, "methods": {}}
    for method in ordered_methods(list(runs_by_method)):
        logged = [(r, s) for r in runs_by_method[method] if (s := _run_series(r)) is not None]
        if not logged:
            continue
        series = [corr for _, (corr, _) in logged]
        n = max(len(c) for c in series)
        by_design = [_mean([c[i] for c in series if i < len(c)]) for i in range(n)]
        run_means = [_mean(c) for c in series]
        out["methods"][method] = {
            "color": method_color(method),
            "seeds": [r.seed for r, _ in logged],
            "runs": [str(r.path) for r, _ in logged],
            "per_seed": series,
            "designs_counted": [counts for _, (_, counts) in logged],
            "design": list(range(1, n + 1)),
            "mean": by_design,
            "run_means": run_means,
            "mean_over_seeds": _mean(run_means),
            "n_seeds_with_value": sum(m is not None for m in run_means),
        }
    return out


def has_values(data: Mapping[str, Any]) -> bool:
    """Whether :func:`rank_correlation`'s ``data`` holds a correlation to draw (a short run's
    choices rest on fewer than 3 designs and have none)."""
    return any(v is not None for e in data["methods"].values() for s in e["per_seed"] for v in s)
