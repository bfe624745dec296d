"""The report's figures (paper Figs. 1, 4, 5; Figs. 8-10 are in :mod:`cosil.analysis.strip`).

Every ``plot_*`` function writes one PNG atomically and returns the data it plotted (computed by
:mod:`cosil.analysis.stats`: plain lists, JSON-able), so tests and ``report.json`` can check the
pictures against the logs. Bands are mean +- std across seeds (see :mod:`cosil.analysis.stats`
for how seeds are aligned).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from numpy.typing import NDArray

from cosil.analysis import stats
from cosil.analysis.stats import RunsByMethod
from cosil.analysis.style import legend_below, method_color, method_label
from cosil.runs.atomic import atomic_write

__all__ = [
    "plot_design_parameters",
    "plot_episode_returns",
    "plot_order_scores",
    "plot_sorted_scores",
]

_DPI = 110
#: the design-parameter axes' label: the robots' design spaces give no units (lengths in m for
#: HalfCheetah, Walker and Humanoid; Go1's abduction range is an angle)
PARAMETER_LABEL = "design parameter"
_BOOTSTRAP_SHADE = "#e6e6e6"


def _save(fig: Figure, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI)
    atomic_write(path, lambda f: f.write(buf.getvalue()))


def _band(
    ax: Any,
    x: NDArray,
    stack: NDArray,
    method: str,
    within: tuple[float, float] | None = None,
    **line: Any,
) -> None:
    """The mean over seeds, and +- std as a band (clipped to ``within``, where the values
    cannot go: a design parameter's box)."""
    mean, std = stack.mean(axis=0), stack.std(axis=0)
    colour = method_color(method)
    label = f"{method_label(method)} (n={stack.shape[0]})"
    ax.plot(x, mean, color=colour, label=label, **line)
    if stack.shape[0] > 1:
        low, high = mean - std, mean + std
        if within is not None:
            low, high = np.clip(low, *within), np.clip(high, *within)
        ax.fill_between(x, low, high, color=colour, alpha=0.2, linewidth=0)


def _finish(fig: Figure, ax: Any, title: str, xlabel: str, ylabel: str) -> None:
    """Titles, labels, a grid and the legend below the axes, off the curves."""
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    legend_below(fig, *ax.get_legend_handles_labels())


def steps_axis(ax: Any, steps: Sequence[float]) -> None:
    """Env steps on a top axis, for an x axis of episodes: ``steps[k - 1]`` is the mean
    cumulative env steps after episode k (:func:`cosil.analysis.stats.env_steps`)."""
    if len(steps) < 2:
        return
    episodes = np.arange(len(steps) + 1, dtype=float)
    cum = np.concatenate([[0.0], np.asarray(steps, dtype=float)])
    slope = cum[-1] / episodes[-1]  # outside the episodes (the axes' margins): the mean rate

    def forward(x: NDArray) -> NDArray:
        x = np.asarray(x, dtype=float)
        inside = (x >= 0) & (x <= episodes[-1])
        return np.where(inside, np.interp(x, episodes, cum), x * slope)

    def inverse(y: NDArray) -> NDArray:
        y = np.asarray(y, dtype=float)
        inside = (y >= 0) & (y <= cum[-1])
        return np.where(inside, np.interp(y, cum, episodes), y / slope)

    top = ax.secondary_xaxis("top", functions=(forward, inverse))
    top.set_xlabel("env steps (mean over the runs shown)", fontsize="small")
    top.tick_params(labelsize="small")


def _score_label(runs_by_method: RunsByMethod) -> str:
    fractions = {r.top_fraction for runs in runs_by_method.values() for r in runs}
    if len(fractions) == 1:
        return f"design score (mean of best {fractions.pop():.0%} of episodes)"
    return "design score (mixed top fractions!)"


def _shade_bootstrap(ax: Any, runs_by_method: RunsByMethod) -> None:
    """Grey background over the bootstrap designs (plain SAC on random designs, Sec. 4.1)."""
    ends = [
        max(d.end_episode for d in r.designs if d.phase == "bootstrap")
        for runs in runs_by_method.values()
        for r in runs
        if any(d.phase == "bootstrap" for d in r.designs)
    ]
    if ends:
        # Episodes are drawn at 1, 2, ...: the shade spans them whole, ending where the
        # first design-change line stands (halfway to the next episode).
        end = float(np.median(ends)) + 0.5
        ax.axvspan(0.5, end, color=_BOOTSTRAP_SHADE, zorder=0, label="bootstrap designs")


# ----------------------------------------------------------------------------- Fig. 1
def plot_sorted_scores(
    task: str, runs_by_method: RunsByMethod, out_path: Path, *, include_bootstrap: bool = True
) -> dict[str, Any]:
    """Fig. 1: each seed's design scores sorted worst to best, aligned by rank, mean +- std.

    Returns :func:`cosil.analysis.stats.sorted_scores`.
    """
    data = stats.sorted_scores(task, runs_by_method, include_bootstrap=include_bootstrap)
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.subplots()
    for method, entry in data["methods"].items():
        x = np.array(entry["rank"])
        _band(ax, x, stats.seed_stack(entry), method, marker="o", markersize=3)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # a rank is a whole number
    _finish(
        fig,
        ax,
        f"{task}: designs sorted by score (worst to best)",
        "design rank (worst to best)",
        _score_label(runs_by_method),
    )
    _save(fig, out_path)
    return data


# ----------------------------------------------------------------------------- Fig. 4
def plot_order_scores(
    task: str, runs_by_method: RunsByMethod, out_path: Path, *, include_bootstrap: bool = True
) -> dict[str, Any]:
    """Fig. 4: design scores in the order the designs were met, against the episode at which
    each design finished (cumulative over the run); mean +- std across seeds by design index.

    Returns :func:`cosil.analysis.stats.order_scores`.
    """
    data = stats.order_scores(task, runs_by_method, include_bootstrap=include_bootstrap)
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.subplots()
    for method, entry in data["methods"].items():
        x = np.array(entry["episodes"])
        _band(ax, x, stats.seed_stack(entry), method, marker="o", markersize=3)
    if include_bootstrap:
        _shade_bootstrap(ax, runs_by_method)
    data["env_steps"] = stats.env_steps(runs_by_method)
    steps_axis(ax, data["env_steps"])
    _finish(
        fig,
        ax,
        f"{task}: design scores in the order met",
        "episodes (cumulative, at the end of each design)",
        _score_label(runs_by_method),
    )
    _save(fig, out_path)
    return data


# ----------------------------------------------------------------------------- Fig. 5
def plot_design_parameters(
    task: str,
    runs_by_method: RunsByMethod,
    out_path: Path,
    *,
    names: Sequence[str] | None = None,
    bounds: tuple[Sequence[float], Sequence[float]] | None = None,
    default: Sequence[float] | None = None,
) -> dict[str, Any]:
    """Fig. 5: each design parameter over the run (mean +- std across seeds by design index,
    the band clipped to the design box), with the box's bounds dashed and the stock design
    dotted.

    Returns :func:`cosil.analysis.stats.design_parameters`.
    """
    data = stats.design_parameters(task, runs_by_method, names=names, bounds=bounds)
    dim = stats.design_dim(runs_by_method)
    cols = min(3, dim)
    rows_n = -(-dim // cols)
    fig = Figure(figsize=(4.0 * cols, 2.9 * rows_n + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows_n, cols, squeeze=False)).ravel()
    for method, entry in data["methods"].items():
        x, per_seed = np.array(entry["episodes"]), np.array(entry["per_seed"])
        for i in range(dim):
            box = None if bounds is None else (bounds[0][i], bounds[1][i])
            _band(axes[i], x, per_seed[:, :, i], method, box, marker="o", markersize=2.5)
    for i, ax in enumerate(axes):
        if i < dim:
            _parameter_axes(ax, data["names"][i], i, bounds, default)
        else:
            ax.set_visible(False)
    legend_below(fig, *axes[0].get_legend_handles_labels())
    fig.suptitle(f"{task}: design parameters over the run")
    _save(fig, out_path)
    return data


def _parameter_axes(
    ax: Any,
    name: str,
    i: int,
    bounds: tuple[Sequence[float], Sequence[float]] | None,
    default: Sequence[float] | None,
) -> None:
    """Parameter ``i``'s panel: bounds dashed (and the y range just beyond them), stock dotted."""
    if bounds is not None:
        for v, word in ((bounds[0][i], "bounds"), (bounds[1][i], None)):
            ax.axhline(v, color="grey", linestyle="--", linewidth=1, label=word)
        pad = 0.05 * (bounds[1][i] - bounds[0][i])
        ax.set_ylim(bounds[0][i] - pad, bounds[1][i] + pad)
    if default is not None:
        ax.axhline(default[i], color="grey", linestyle=":", linewidth=1, label="stock")
    ax.set_title(name)
    ax.set_xlabel("episodes")
    ax.set_ylabel(PARAMETER_LABEL)
    ax.grid(True, alpha=0.3)


# ----------------------------------------------------------------------------- returns
def plot_episode_returns(task: str, runs_by_method: RunsByMethod, out_path: Path) -> dict[str, Any]:
    """Episode environment return against episodes, mean +- std across seeds, with the
    episodes at which the design changed as faint vertical lines.

    Returns :func:`cosil.analysis.stats.episode_returns`.
    """
    data = stats.episode_returns(task, runs_by_method)
    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    ax = fig.subplots()
    for method, entry in data["methods"].items():
        x = np.array(entry["episodes"])
        _band(ax, x, stats.seed_stack(entry), method, linewidth=1)
    for i, e in enumerate(data["design_changes"]):
        ax.axvline(
            e + 0.5,
            color="grey",
            linestyle=":",
            linewidth=0.8,
            zorder=0,
            label="design change" if i == 0 else None,
        )
    _shade_bootstrap(ax, runs_by_method)
    data["env_steps"] = stats.env_steps(runs_by_method)
    steps_axis(ax, data["env_steps"])
    _finish(fig, ax, f"{task}: episode return", "episode", "environment return")
    _save(fig, out_path)
    return data
