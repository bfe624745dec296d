"""The learner's diagnostics across seeds: Q values, imitation return, the demonstration set.

Reads what :mod:`~cosil.analysis.runfiles` loaded from each run's ``diagnostics.csv`` (and
``il_return`` from ``metrics.csv``). Series are aligned by episode index and truncated to the
shortest seed that has the column; means and stds (ddof 0) skip missing cells (NaN), and a
position no seed has is ``None`` in the output (``report.json`` holds no NaN). A panel whose
every value is one constant up to float noise (alpha with ``auto_entropy`` off) is
:func:`fixed_value`: the figure says its value instead of drawing it.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cosil.analysis.results import RunData
from cosil.analysis.style import method_color, ordered_methods

__all__ = [
    "CONSTANT_RTOL", "PANELS", "Panel", "diagnostic_series", "fixed_value", "has_diagnostics",
]  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Panel:
    """One panel of the diagnostics figure: its columns, each drawn in its line style."""

    title: str
    ylabel: str
    columns: tuple[tuple[str, str], ...]  #: (column, line style)


PANELS = (
    Panel("Q estimates (online updates)", "Q", (("online_q_rl", "-"), ("online_q_il", "--"))),
    Panel("Imitation return (metrics.csv)", "IL return", (("il_return", "-"),)),
    Panel(
        "Demonstration set D (after the episode)",
        "demo return",
        (("demo_return_mean", "-"), ("demo_return_min", ":"), ("demo_return_max", "-.")),
    ),
    Panel("Entropy temperature alpha", "alpha", (("online_alpha", "-"),)),
    Panel("Policy entropy", "entropy", (("online_entropy", "-"),)),
)
_FROM_METRICS = ("il_return",)


def has_diagnostics(runs_by_method: Mapping[str, Sequence[RunData]]) -> bool:
    return any(r.diagnostics is not None for rs in runs_by_method.values() for r in rs)


def _column(run: RunData, name: str) -> NDArray[np.float64] | None:
    """``name`` of ``run`` by episode index (NaN where a row is missing), or ``None`` where it
    has no value at all."""
    if name in _FROM_METRICS:
        if run.diagnostics is None:
            return None  # the figure is about runs that log diagnostics
        episodes, values = run.episode, getattr(run, name)
    elif run.diagnostics is None or name not in run.diagnostics:
        return None
    else:
        episodes, values = run.diagnostics.get("episode"), run.diagnostics[name]
    if episodes is None or len(episodes) != len(values):
        return None
    index = np.asarray(episodes, np.float64)
    ok = np.isfinite(index) & (index >= 0)
    if not ok.any():
        return None
    index = index[ok].astype(np.int64)
    placed = np.full(int(index.max()) + 1, np.nan)
    placed[index] = np.asarray(values, np.float64)[ok]
    return placed if np.isfinite(placed).any() else None


def _nan_to_none(values: NDArray[np.float64]) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in values]


def _series(runs: Sequence[RunData], name: str) -> dict[str, Any] | None:
    kept = [(r, v) for r in runs if (v := _column(r, name)) is not None]
    if not kept:
        return None
    n = min(len(v) for _, v in kept)
    stack = np.array([v[:n] for _, v in kept], dtype=np.float64).reshape(len(kept), n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN position is None
        mean, std = np.nanmean(stack, axis=0), np.nanstd(stack, axis=0)
    return {
        "seeds": [r.seed for r, _ in kept],
        "episodes": list(range(1, n + 1)),
        "mean": _nan_to_none(mean),
        "std": _nan_to_none(std),
        "truncated_from": max(len(v) for _, v in kept),
    }


def diagnostic_series(task: str, runs_by_method: Mapping[str, Sequence[RunData]]) -> dict[str, Any]:
    """Every :data:`PANELS` column per method (``methods[m]["columns"][column]``)."""
    data: dict[str, Any] = {"task": task, "methods": {}}
    wanted = [c for p in PANELS for c, _ in p.columns]
    for method in ordered_methods(list(runs_by_method)):
        runs = runs_by_method[method]
        columns = {c: s for c in wanted if (s := _series(runs, c)) is not None}
        if columns:
            data["methods"][method] = {"color": method_color(method), "columns": columns}
    return data


#: values that differ by less than this, relative to their size, are one constant: episode
#: means are float32 sums of thousands of updates, so a fixed alpha comes back with noise ~1e-6
CONSTANT_RTOL = 1e-4


def fixed_value(panel: Panel, methods: Mapping[str, Any]) -> float | None:
    """The value (to 4 digits) every mean and every seed of ``panel``'s columns holds, across
    all ``methods`` (:func:`diagnostic_series`'s), up to :data:`CONSTANT_RTOL`; else ``None``."""
    means: list[float] = []
    spread, longest = 0.0, 0
    for entry in methods.values():
        for column, _ in panel.columns:
            series = entry["columns"].get(column)
            if series is not None:
                values = [v for v in series["mean"] if v is not None]
                means, longest = means + values, max(longest, len(values))
                spread = max([spread, *(v for v in series["std"] if v is not None)])
    if longest < 2:  # one episode's value says nothing of whether it stays fixed
        return None
    low, high = min(means), max(means)
    tol = CONSTANT_RTOL * max(abs(low), abs(high), 1e-12)
    if high - low > tol or spread > tol:
        return None
    return float(f"{(low + high) / 2:.4g}")
