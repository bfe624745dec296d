"""Figs. 8-10: the designs one run evolved, rendered side by side at one scale and labelled.

Every tile is rendered from the robot's fixed camera (:mod:`cosil.envs.camera`: its distance
fitted once to the default design), so a limb twice as long looks twice as long. A narrow robot
(Walker) fills little of a wide tile, so every tile is cut, without scaling, to one common width
around the robot's pixels (MuJoCo's segmentation render): the tiles stay at one scale and the
robot is seen large on the page. Each tile is labelled with its design id, score and
parameter values (names from :func:`cosil.analysis.results.robot_space`), as many a line as fit.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from cosil.analysis import stats
from cosil.analysis.results import DesignRecord, RunData, robot_space
from cosil.analysis.style import method_label
from cosil.envs.render import common_camera_scale
from cosil.runs.atomic import atomic_write

__all__ = ["design_label", "plot_design_strip"]

_DPI = 110
_PER_LINE = 3  # parameters per label line: six HalfCheetah lengths fit a tile in two lines
LABEL_POINTS = 9.0  #: label font size: readable where the page shows the strip 1100 px wide
_MIN_ASPECT = 0.75  # a cut tile is at least this wide for its height (room for the label)


def design_label(
    record: DesignRecord, names: Sequence[str] | None, per_line: int = _PER_LINE
) -> str:
    """``"design <id>  score <s>"`` (``(bootstrap)`` after a bootstrap design: random, not
    chosen) and the design's ``name value`` pairs, ``per_line`` a line. The tiles' order is
    their place in the strip: no number of its own beside the design id."""
    names = list(names) if names else [f"x{i}" for i in range(len(record.design))]
    pairs = [f"{n} {v:.3g}" for n, v in zip(names, record.design, strict=False)]
    lines = ["  ".join(pairs[i : i + per_line]) for i in range(0, len(pairs), per_line)]
    head = f"design {record.design_id}  score {record.score:.1f}"
    head += " (bootstrap)" if record.phase == "bootstrap" else ""
    return "\n".join([head, *lines])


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
    they were evolved, rendered at one camera distance (the robot's, backed off by
    ``camera_scale`` where the tallest would not fit) and labelled with id, score and
    parameters.

    Raises ``RenderingUnavailable`` when no GL backend loads. Returns ``{"design_ids",
    "scores", "labels", "camera_distance", ...}``.
    """
    picked = [run.designs[i] for i in stats.strip_indices(len(run.designs), max_designs)]
    if not picked:
        raise ValueError(f"{run.path}: no finished designs to render")
    width, height = tile
    # one camera for the strip, backed off for its tallest design (one scale, nothing cut off)
    scale = common_camera_scale(robot, [np.asarray(d.design) for d in picked])
    frames = _cut([_render(robot, d.design, width, height, scale) for d in picked])
    names, _, _, _ = robot_space(robot)
    per_line = _pairs_per_line(frames[0].shape[1], names, picked[0])
    labels = [design_label(d, names, per_line) for d in picked]
    fig = _tiled(frames, labels, columns, len(labels[0].splitlines()))
    fig.suptitle(
        f"{robot}: designs evolved by {method_label(run.reported_method)} (seed {run.seed}), "
        "left to right, row by row, at one scale",
        fontsize=10,
    )
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI)
    atomic_write(out_path, lambda f: f.write(buf.getvalue()))
    return {
        "robot": robot,
        "method": run.reported_method,
        "seed": run.seed,
        "run": str(run.path),
        "design_ids": [d.design_id for d in picked],
        "scores": [d.score for d in picked],
        "labels": labels,
        "camera_distance": _camera_distance(robot, width, height),
        "camera_scale": scale,
        "tile_width": int(frames[0].shape[1]),
    }


def _render(
    robot: str, design: Sequence[float], width: int, height: int, scale: float
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """An RGB frame of ``design`` in its start pose from the robot's camera at ``scale`` times
    its distance (as :func:`cosil.envs.render.render_design`), and the robot's pixels."""
    import cosil.envs

    env = cosil.envs.make(robot, render_mode="rgb_array", width=width, height=height).unwrapped
    env.camera_scale = scale
    try:
        env.reset(seed=0, options={"design": np.asarray(design, dtype=np.float64)})
        frame = env.render()  # raises RenderingUnavailable without GL
        ids = env.renderer.geom_ids()
        body = env.model.geom_bodyid[np.clip(ids, 0, env.model.ngeom - 1)]
        return frame, (ids >= 0) & (body > 0)  # body 0 is the world: the floor
    finally:
        env.close()


def _cut(rendered: Sequence[tuple[NDArray[np.uint8], NDArray[np.bool_]]]) -> list[NDArray]:
    """Each frame cut to one common width around its robot's pixels (never scaled)."""
    height, width = rendered[0][0].shape[:2]
    spans = []
    for _, mask in rendered:
        cols = np.flatnonzero(mask.any(axis=0))
        spans.append((int(cols[0]), int(cols[-1])) if cols.size else (0, width - 1))
    widest = max(hi - lo + 1 for lo, hi in spans)
    cut = min(width, max(int(widest * 1.3) + 16, int(_MIN_ASPECT * height)))
    frames = []
    for (frame, _), (lo, hi) in zip(rendered, spans, strict=True):
        left = min(max(0, (lo + hi + 1) // 2 - cut // 2), width - cut)
        frames.append(frame[:, left : left + cut])
    return frames


def _pairs_per_line(tile_px: int, names: Sequence[str] | None, record: DesignRecord) -> int:
    """How many ``name value`` pairs fit a tile's width at :data:`LABEL_POINTS`."""
    char_px = 0.6 * LABEL_POINTS * _DPI / 72  # a proportional font's mean character width
    sample = design_label(record, names, per_line=1).splitlines()[1:]
    pair_chars = max((len(p) for p in sample), default=10) + 2
    return max(1, min(_PER_LINE * 2, int(tile_px / (char_px * pair_chars))))


def _tiled(frames: Sequence[np.ndarray], labels: Sequence[str], columns: int, lines: int) -> Figure:
    """A figure of ``frames`` in rows of ``columns``, each titled with its label."""
    cols = min(columns, len(frames))
    rows = -(-len(frames) // cols)
    height, width = frames[0].shape[:2]
    tile_w = max(2.4, width / _DPI)  # about one figure pixel per rendered pixel
    label_h = (LABEL_POINTS / 72 * 1.25) * lines + 0.1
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
        ax.set_title(label, fontsize=LABEL_POINTS)
    return fig


def _camera_distance(robot: str, width: int, height: int) -> float:
    import cosil.envs

    env = cosil.envs.make(robot, width=width, height=height).unwrapped
    try:
        return float(env.camera().distance)
    finally:
        env.close()
