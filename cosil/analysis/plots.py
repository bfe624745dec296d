"""The report's figures (paper Figs. 1, 4, 5, 8-10), one per robot per kind.

Every ``plot_*`` function writes one PNG atomically and returns the data it plotted (plain
lists, JSON-able), so tests and ``report.json`` can check the pictures against the logs.

Across seeds, curves are aligned by position (rank in Fig. 1, design index in Figs. 4/5,
episode index in the return curve) and truncated to the shortest seed, so every plotted mean is
over the same number of seeds; the dropped tail is reported as ``truncated_from``. Bands are
mean +- the population standard deviation (ddof 0) across seeds.
"""

from __future__ import annotations

import io
import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from cosil.envs.render import common_camera_scale, render_design
from cosil.runs.atomic import atomic_write

if TYPE_CHECKING:
    from cosil.analysis.report import RunData

__all__ = [
    "LABELS",
    "PALETTE",
    "method_color",
    "method_label",
    "ordered_methods",
    "plot_design_parameters",
    "plot_design_strip",
    "plot_episode_returns",
    "plot_order_scores",
    "plot_sorted_scores",
    "strip_indices",
]

#: Fixed colour per method, as in the paper's figures (CoSIL orange, Coadapt blue, COIL black).
PALETTE: dict[str, str] = {
    "cosil": "#ff7f0e",
    "cosil-no-update": "#2ca02c",
    "coadapt": "#1f77b4",
    "coil": "#000000",
}
LABELS: dict[str, str] = {
    "cosil": "CoSIL",
    "cosil-no-update": "CoSIL (no update)",
    "coadapt": "Coadapt (r_RL only)",
    "coil": "COIL (r_IL only)",
}
# Other methods get a colour from their name's hash: the same in every figure and report.
_EXTRA_COLOURS = ("#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")

_DPI = 110
_BOOTSTRAP_SHADE = "#e6e6e6"

RunsByMethod = Mapping[str, Sequence["RunData"]]


def method_color(method: str) -> str:
    """The method's colour: fixed for the paper's four, stable by name for any other."""
    if method in PALETTE:
        return PALETTE[method]
    return _EXTRA_COLOURS[zlib.crc32(method.encode()) % len(_EXTRA_COLOURS)]


def method_label(method: str) -> str:
    return LABELS.get(method, method)


def ordered_methods(methods: Sequence[str]) -> list[str]:
    """The paper's methods first in a fixed order, then any others alphabetically."""
    known = [m for m in PALETTE if m in methods]
    return known + sorted(set(methods) - set(known))


def _save(fig: Figure, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI)
    atomic_write(path, lambda f: f.write(buf.getvalue()))


def _aligned(rows: Sequence[Sequence[float]]) -> tuple[NDArray[np.float64], int]:
    """Rows truncated to the shortest, stacked (seeds x n), and the longest row's length."""
    n = min(len(r) for r in rows)
    return np.array([list(r)[:n] for r in rows], dtype=np.float64).reshape(len(rows), n), max(
        len(r) for r in rows
    )


def _band(ax: Any, x: NDArray, stack: NDArray, method: str, **line: Any) -> None:
    mean, std = stack.mean(axis=0), stack.std(axis=0)
    colour = method_color(method)
    label = f"{method_label(method)} (n={stack.shape[0]})"
    ax.plot(x, mean, color=colour, label=label, **line)
    if stack.shape[0] > 1:
        ax.fill_between(x, mean - std, mean + std, color=colour, alpha=0.2, linewidth=0)


def _finish(fig: Figure, ax: Any, title: str, xlabel: str, ylabel: str) -> None:
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    fig.tight_layout()


def _designs(run: RunData, include_bootstrap: bool) -> list:
    return [d for d in run.designs if include_bootstrap or d.phase != "bootstrap"]


def _method_entry(
    method: str, runs: Sequence[RunData], rows: list[list[float]], **extra: Any
) -> dict[str, Any] | None:
    keep = [(r, row) for r, row in zip(runs, rows, strict=True) if row]
    if not keep:
        return None
    stack, longest = _aligned([row for _, row in keep])
    return {
        "color": method_color(method),
        "seeds": [r.seed for r, _ in keep],
        "runs": [str(r.path) for r, _ in keep],
        "per_seed": [row for _, row in keep],
        "mean": stack.mean(axis=0).tolist(),
        "std": stack.std(axis=0).tolist(),
        "truncated_from": longest,
        **extra,
    }


# ----------------------------------------------------------------------------- Fig. 1
def plot_sorted_scores(
    task: str, runs_by_method: RunsByMethod, out_path: Path, *, include_bootstrap: bool = True
) -> dict[str, Any]:
    """Fig. 1: each seed's design scores sorted worst to best, aligned by rank, mean +- std.

    Returns ``{"methods": {method: {"rank", "mean", "std", "per_seed" (each seed's sorted
    scores, untruncated), "seeds", ...}}}``.
    """
    fig = Figure(figsize=(7.0, 4.2))
    ax = fig.subplots()
    data: dict[str, Any] = {"task": task, "include_bootstrap": include_bootstrap, "methods": {}}
    for method in ordered_methods(list(runs_by_method)):
        runs = runs_by_method[method]
        rows = [sorted(d.score for d in _designs(r, include_bootstrap)) for r in runs]
        entry = _method_entry(method, runs, rows)
        if entry is None:
            continue
        entry["rank"] = list(range(1, len(entry["mean"]) + 1))
        data["methods"][method] = entry
        _band(ax, np.array(entry["rank"]), _stack(entry), method, marker="o", markersize=3)
    _finish(
        fig,
        ax,
        f"{task}: designs sorted by score (worst to best)",
        "design rank (worst to best)",
        _score_label(runs_by_method),
    )
    _save(fig, out_path)
    return data


def _stack(entry: Mapping[str, Any]) -> NDArray[np.float64]:
    n = len(entry["mean"])
    return np.array([row[:n] for row in entry["per_seed"]], dtype=np.float64)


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
        ax.axvspan(
            0, float(np.median(ends)), color=_BOOTSTRAP_SHADE, zorder=0, label="bootstrap designs"
        )


# ----------------------------------------------------------------------------- Fig. 4
def plot_order_scores(
    task: str, runs_by_method: RunsByMethod, out_path: Path, *, include_bootstrap: bool = True
) -> dict[str, Any]:
    """Fig. 4: design scores in the order the designs were met, against the episode at which
    each design finished (cumulative over the run); mean +- std across seeds by design index.

    Returns ``{"methods": {method: {"episodes" (mean over seeds), "mean", "std", "per_seed",
    "design_ids" (per seed), ...}}}``.
    """
    fig = Figure(figsize=(7.0, 4.2))
    ax = fig.subplots()
    data: dict[str, Any] = {"task": task, "include_bootstrap": include_bootstrap, "methods": {}}
    for method in ordered_methods(list(runs_by_method)):
        runs = runs_by_method[method]
        designs = [_designs(r, include_bootstrap) for r in runs]
        rows = [[d.score for d in ds] for ds in designs]
        entry = _method_entry(method, runs, rows)
        if entry is None:
            continue
        n = len(entry["mean"])
        ends = np.array([[d.end_episode for d in ds][:n] for ds in designs if ds], dtype=float)
        entry["episodes"] = ends.mean(axis=0).tolist()
        entry["design_ids"] = [[d.design_id for d in ds] for ds in designs if ds]
        data["methods"][method] = entry
        _band(ax, np.array(entry["episodes"]), _stack(entry), method, marker="o", markersize=3)
    if include_bootstrap:
        _shade_bootstrap(ax, runs_by_method)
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
    """Fig. 5: each design parameter over the run (mean +- std across seeds by design index),
    with the design box's bounds dashed and the stock design dotted.

    Returns ``{"names", "low", "high", "methods": {method: {"episodes", "mean" (designs x
    params), "std", "per_seed" (seeds x designs x params), ...}}}``.
    """
    dims = {len(d.design) for runs in runs_by_method.values() for r in runs for d in r.designs}
    if len(dims) != 1:
        raise ValueError(f"{task}: design vectors of different lengths {sorted(dims)}")
    dim = dims.pop()
    names = list(names) if names is not None else [f"xi[{i}]" for i in range(dim)]
    cols = min(3, dim)
    rows_n = -(-dim // cols)
    fig = Figure(figsize=(4.0 * cols, 2.9 * rows_n + 0.6))
    axes = np.atleast_1d(fig.subplots(rows_n, cols, squeeze=False)).ravel()
    data: dict[str, Any] = {
        "task": task,
        "names": names,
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
        x = ends.mean(axis=0)
        for i in range(dim):
            _band(axes[i], x, per_seed[:, :, i], method, marker="o", markersize=2.5)
        data["methods"][method] = {
            "color": method_color(method),
            "seeds": [r.seed for r in runs],
            "episodes": x.tolist(),
            "mean": per_seed.mean(axis=0).tolist(),
            "std": per_seed.std(axis=0).tolist(),
            "per_seed": per_seed.tolist(),
            "truncated_from": max(len(r.designs) for r in runs),
        }
    for i, ax in enumerate(axes):
        if i >= dim:
            ax.set_visible(False)
            continue
        if bounds is not None:
            for v, word in ((bounds[0][i], "bounds"), (bounds[1][i], None)):
                ax.axhline(v, color="grey", linestyle="--", linewidth=1, label=word)
            pad = 0.05 * (bounds[1][i] - bounds[0][i])
            ax.set_ylim(bounds[0][i] - pad, bounds[1][i] + pad)
        if default is not None:
            ax.axhline(default[i], color="grey", linestyle=":", linewidth=1, label="stock")
        ax.set_title(names[i])
        ax.set_xlabel("episodes")
        ax.set_ylabel("value")
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(6, len(labels)), fontsize="small")
    fig.suptitle(f"{task}: design parameters over the run")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    _save(fig, out_path)
    return data


# ----------------------------------------------------------------------------- returns
def plot_episode_returns(task: str, runs_by_method: RunsByMethod, out_path: Path) -> dict[str, Any]:
    """Episode environment return against episodes, mean +- std across seeds, with the
    episodes at which the design changed as faint vertical lines.

    Returns ``{"design_changes" (episode counts), "methods": {method: {"episodes", "mean",
    "std", "per_seed", ...}}}``.
    """
    fig = Figure(figsize=(8.0, 4.2))
    ax = fig.subplots()
    changes: set[int] = set()
    data: dict[str, Any] = {"task": task, "methods": {}}
    for method in ordered_methods(list(runs_by_method)):
        runs = runs_by_method[method]
        rows = [r.env_return[np.argsort(r.episode, kind="stable")].tolist() for r in runs]
        entry = _method_entry(method, runs, rows)
        if entry is None:
            continue
        entry["episodes"] = list(range(1, len(entry["mean"]) + 1))
        data["methods"][method] = entry
        for r in runs:
            changes.update(d.end_episode for d in r.designs[:-1])
        _band(ax, np.array(entry["episodes"]), _stack(entry), method, linewidth=1)
    data["design_changes"] = sorted(changes)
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
    _finish(fig, ax, f"{task}: episode return", "episode", "environment return")
    _save(fig, out_path)
    return data


# ----------------------------------------------------------------------------- Figs. 8-10
def strip_indices(n: int, k: int = 10) -> list[int]:
    """At most ``k`` indices of ``n`` items, evenly spread, first and last included."""
    if n <= k:
        return list(range(n))
    return sorted({int(round(i)) for i in np.linspace(0, n - 1, k)})


def plot_design_strip(
    robot: str,
    run: RunData,
    out_path: Path,
    *,
    max_designs: int = 10,
    tile: tuple[int, int] = (320, 240),
    columns: int = 5,
) -> dict[str, Any]:
    """Figs. 8-10: at most ``max_designs`` of ``run``'s designs, evenly picked in the order
    they were evolved, rendered at one common camera scale and labelled with index and score.

    Raises ``RenderingUnavailable`` when no GL backend loads. Returns ``{"design_ids",
    "scores", "camera_scale", ...}``.
    """
    picked = [run.designs[i] for i in strip_indices(len(run.designs), max_designs)]
    if not picked:
        raise ValueError(f"{run.path}: no finished designs to render")
    vectors = [np.asarray(d.design, dtype=np.float64) for d in picked]
    scale = common_camera_scale(robot, vectors)
    width, height = tile
    frames = [
        render_design(robot, v, width=width, height=height, camera_scale=scale) for v in vectors
    ]
    cols = min(columns, len(frames))
    rows_n = -(-len(frames) // cols)
    # Constrained layout leaves room for each tile's two-line label between the rows.
    fig = Figure(
        figsize=(2.4 * cols, (2.4 * height / width + 0.45) * rows_n + 0.4), layout="constrained"
    )
    axes = np.atleast_1d(fig.subplots(rows_n, cols, squeeze=False)).ravel()
    for ax in axes:
        ax.set_axis_off()
    for k, (ax, frame, d) in enumerate(zip(axes, frames, picked, strict=False)):
        ax.imshow(frame)
        ax.set_title(f"{k + 1}. design {d.design_id}\nscore {d.score:.1f}", fontsize=8)
    fig.suptitle(
        f"{robot}: designs evolved by {method_label(run.method)} (seed {run.seed}), "
        "left to right, row by row",
        fontsize=10,
    )
    _save(fig, out_path)
    return {
        "robot": robot,
        "method": run.method,
        "seed": run.seed,
        "run": str(run.path),
        "design_ids": [d.design_id for d in picked],
        "scores": [d.score for d in picked],
        "camera_scale": float(scale),
    }
