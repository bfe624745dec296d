"""How widely each run explored the design box, per run and per method.

Designs are normalised to the unit box, u = (xi - low) / (high - low), with the box from
:func:`cosil.analysis.results.robot_space`. Per run:

* ``distinct`` / ``distinct_all``: designs that differ from every earlier one by more than
  :data:`TOLERANCE` (in box units) in some parameter, among the optimised (non-bootstrap)
  designs / among all designs trained;
* ``mean_pairwise_distance``: mean Euclidean distance in u between the optimised designs
  (every pair, repeats included: it measures where training time went), and ``param_std``:
  each parameter's std in u (ddof 0);
* ``on_bound`` / ``on_bound_fraction``: parameters of optimised designs within
  :data:`TOLERANCE` of a bound, as a count and as a fraction of all (designs x parameters);
* ``near_bound`` / ``near_bound_fraction``: the same within :data:`NEAR_BOUND` (2% of the
  parameter's range) of a bound: designs pressed against the box, where a surrogate that
  sends them there is extrapolating.

Per method, each number's mean and std (ddof 0) across runs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cosil.analysis.results import RunData
from cosil.analysis.style import method_color, ordered_methods

__all__ = ["NEAR_BOUND", "TOLERANCE", "count_distinct", "exploration", "run_exploration"]

TOLERANCE = 1e-6  #: box units: closer than this is the same design / on the bound
NEAR_BOUND = 0.02  #: box units: closer than this to a bound is "near a bound"

_SUMMED = (
    "distinct", "distinct_all", "mean_pairwise_distance", "on_bound", "on_bound_fraction",
    "near_bound", "near_bound_fraction",
)  # fmt: skip


def count_distinct(u: NDArray[np.float64], tol: float = TOLERANCE) -> int:
    """How many rows of ``u`` differ from every earlier kept row by > ``tol`` somewhere."""
    kept: list[NDArray[np.float64]] = []
    for row in u:
        if all(np.max(np.abs(row - k)) > tol for k in kept):
            kept.append(row)
    return len(kept)


def _mean_pairwise(u: NDArray[np.float64]) -> float | None:
    if len(u) < 2:
        return None
    diff = u[:, None, :] - u[None, :, :]
    dist = np.sqrt((diff**2).sum(axis=-1))
    return float(dist[np.triu_indices(len(u), k=1)].mean())


def run_exploration(
    run: RunData, bounds: tuple[Sequence[float], Sequence[float]]
) -> dict[str, Any]:
    """One run's exploration numbers (see the module docstring)."""
    low, high = (np.asarray(b, dtype=np.float64) for b in bounds)
    span = np.where(high > low, high - low, 1.0)  # a fixed parameter spans nothing
    all_u = np.array([(np.asarray(d.design) - low) / span for d in run.designs], dtype=float)
    opt = [i for i, d in enumerate(run.designs) if d.phase != "bootstrap"]
    u = all_u[opt] if opt else np.zeros((0, low.size))
    top = (high - low) / span
    hits, near = ((np.abs(u) <= tol) | (np.abs(u - top) <= tol) for tol in (TOLERANCE, NEAR_BOUND))
    hits, near = hits & (high > low), near & (high > low)  # a fixed parameter is at no bound
    return {
        "run": str(run.path),
        "seed": run.seed,
        "designs": len(opt),
        "designs_all": len(run.designs),
        "distinct": count_distinct(u),
        "distinct_all": count_distinct(all_u) if len(all_u) else 0,
        "mean_pairwise_distance": _mean_pairwise(u),
        "param_std": u.std(axis=0).tolist() if len(u) else None,
        "on_bound": int(hits.sum()),
        "on_bound_fraction": float(hits.mean()) if hits.size else None,
        "near_bound": int(near.sum()),
        "near_bound_fraction": float(near.mean()) if near.size else None,
    }


def _mean_std(values: Sequence[float | None]) -> dict[str, float | None]:
    kept = [v for v in values if v is not None]
    if not kept:
        return {"mean": None, "std": None}
    return {"mean": float(np.mean(kept)), "std": float(np.std(kept))}


def exploration(
    runs_by_method: Mapping[str, Sequence[RunData]],
    bounds: tuple[Sequence[float], Sequence[float]] | None,
    names: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Per method, each run's :func:`run_exploration` and their means; ``note`` says why not
    when the box is unknown or no run has a finished design."""
    if bounds is None:
        return {"methods": {}, "note": "design box unknown: exploration not computed"}
    out: dict[str, Any] = {"tolerance": TOLERANCE, "near_bound": NEAR_BOUND, "methods": {}}
    out["names"] = list(names or [])
    for method in ordered_methods(list(runs_by_method)):
        runs = [r for r in runs_by_method[method] if r.designs]
        if not runs:
            continue
        per_run = [run_exploration(r, bounds) for r in runs]
        stds = [p["param_std"] for p in per_run if p["param_std"] is not None]
        out["methods"][method] = {
            "color": method_color(method),
            "per_run": per_run,
            **{key: _mean_std([p[key] for p in per_run]) for key in _SUMMED},
            "param_std": np.mean(stds, axis=0).tolist() if stds else None,
        }
    if not out["methods"]:
        out["note"] = "no finished designs yet: exploration not computed"
    return out
