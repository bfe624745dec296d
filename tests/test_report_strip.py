"""Design strips a reader can read: tiles cut to the robot at one scale, labels that fit."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from test_analysis_stats import make_run

import cosil
from cosil.analysis import strip

TILE = (320, 180)


class Recording(Figure):
    made: list[Figure] = []

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        Recording.made.append(self)


def _strip(
    robot: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, corners: bool = True
) -> tuple[dict, Figure]:
    env = cosil.envs.make(robot).unwrapped
    low, high = env.design_space.low, env.design_space.high
    designs = [tuple(env.default_design), tuple(high), tuple(low), tuple((low + high) / 2)]
    designs = designs if corners else [designs[0], designs[3]]
    run = make_run([("optimised", d, [float(i)]) for i, d in enumerate(designs)])
    run = dataclasses.replace(run, config=run.config | {"robot": robot})
    Recording.made = []
    monkeypatch.setattr(strip, "Figure", Recording)
    data = strip.plot_design_strip(robot, run, tmp_path / f"{robot}.png", tile=TILE)
    [fig] = Recording.made
    return data, fig


def test_a_narrow_robot_is_cut_to_one_width_at_one_scale_with_labels_that_fit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    data, fig = _strip("walker", tmp_path, monkeypatch)
    width, height = TILE
    assert 0.75 * height <= data["tile_width"] < 0.6 * width  # the empty sides are cut off
    images = [ax.get_images()[0].get_array() for ax in fig.axes if ax.get_images()]
    assert len(images) == 4
    assert {im.shape for im in images} == {(height, data["tile_width"], 3)}  # never rescaled
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    for ax in fig.axes[: len(images)]:
        title = ax.title
        assert title.get_fontsize() >= strip.LABEL_POINTS >= 9
        # each label fits over its own tile, not into its neighbours'
        assert title.get_window_extent(renderer).width <= ax.get_window_extent(renderer).width
    # the tallest design is whole: the robot's top is below the tile's top edge
    tall = images[1]
    assert not (np.abs(tall[0].astype(int) - tall[0].mean(axis=0)) > 60).any()


def test_a_wide_robot_keeps_most_of_its_tile(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    data, _ = _strip("halfcheetah", tmp_path, monkeypatch, corners=False)
    assert data["camera_scale"] < 1.1  # none much taller than the stock design
    assert data["tile_width"] >= 0.6 * TILE[0]
