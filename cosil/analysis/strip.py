"""Figs. 8-10: the designs one run evolved, rendered side by side at one scale and labelled.

Every tile is rendered from the robot's fixed camera (:mod:`cosil.envs.camera`: its distance
fitted once to the default design), so a limb twice as long looks twice as long. Each tile is
labelled with its order, design id, score and parameter values (names from
:func:`cosil.analysis.results.robot_space`).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from cosil.analysis import stats
from cosil.analysis.results import DesignRecord, RunData, robot_space
from cosil.analysis.style import method_label
from cosil.envs.render import render_design
from cosil.runs.atomic import atomic_write

__all__ = ["design_label", "plot_design_strip"]

_DPI = 110
_PER_LINE = 3  # parameters per label line: six HalfCheetah lengths fit a tile in two lines


def design_label(k: int, record: DesignRecord, names: Sequence[str] | None) -> str:
    """``"<k>. design <id>  score <s>"`` and the design's ``name value`` pairs, a few a line."""
    names = list(names) if names else [f"x{i}" for i in range(len(record.design))]
    pairs = [f"{n} {v:.3g}" for n, v in zip(names, record.design, strict=False)]
    lines = ["  ".join(pairs[i : i + _PER_LINE]) for i in range(0, len(pairs), _PER_LINE)]
    return "\n".join([f"{k}. design {record.design_id}  score {record.score:.1f}", *lines])


def plot_design_strip(
    robot: str,
    run: RunData,
    out_path: Path,
    *,
    max_designs: int = 10,
    tile: tuple[int, int] = (640, 360),
    columns: int = 5,
) -> dict[str, Any]:
    """Figs. 8-10: at most ``max_designs`` of ``run``'s designs, evenly picked in the order
    they were evolved, rendered at the robot's one camera distance and labelled with order,
    id, score and parameters.

    Raises ``RenderingUnavailable`` when no GL backend loads. Returns ``{"design_ids",
    "scores", "labels", "camera_distance", ...}``.
    """
    picked = [run.designs[i] for i in stats.strip_indices(len(run.designs), max_designs)]
    if not picked:
        raise ValueError(f"{run.path}: no finished designs to render")
    width, height = tile
    frames = [render_design(robot, d.design, width=width, height=height) for d in picked]
    names, _, _, _ = robot_space(robot)
    labels = [design_label(k + 1, d, names) for k, d in enumerate(picked)]
    fig = _tiled(frames, labels, columns, len(labels[0].splitlines()))
    fig.suptitle(
        f"{robot}: designs evolved by {method_label(run.method)} (seed {run.seed}), "
        "left to right, row by row, at one scale",
        fontsize=10,
    )
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI)
    atomic_write(out_path, lambda f: f.write(buf.getvalue()))
    return {
        "robot": robot,
        "method": run.method,
        "seed": run.seed,
        "run": str(run.path),
        "design_ids": [d.design_id for d in picked],
        "scores": [d.score for d in picked],
        "labels": labels,
        "camera_distance": _camera_distance(robot, width, height),
    }


def _tiled(frames: Sequence[np.ndarray], labels: Sequence[str], columns: int, lines: int) -> Figure:
    """A figure of ``frames`` in rows of ``columns``, each titled with its label."""
    cols = min(columns, len(frames))
    rows = -(-len(frames) // cols)
    height, width = frames[0].shape[:2]
    tile_w = max(2.4, width / _DPI)  # about one figure pixel per rendered pixel
    label_h = 0.14 * lines + 0.1
    # Constrained layout leaves room for each tile's label between the rows.
    fig = Figure(
        figsize=(tile_w * cols, (tile_w * height / width + label_h) * rows + 0.4),
        layout="constrained",
    )
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax in axes:
        ax.set_axis_off()
    for ax, frame, label in zip(axes, frames, labels, strict=False):
        ax.imshow(frame)
        ax.set_title(label, fontsize=7.5)
    return fig


def _camera_distance(robot: str, width: int, height: int) -> float:
    import cosil.envs

    env = cosil.envs.make(robot, width=width, height=height).unwrapped
    try:
        return float(env.camera().distance)
    finally:
        env.close()
