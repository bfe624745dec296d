"""Pictures of designs (paper Figs. 8-10): the fixed per-robot camera, videos, design strips."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from policies import SinePolicy

import cosil.envs
from cosil.analysis import results, strip, video
from cosil.envs.render import render_design
from cosil.runs.metrics import DesignLog, EpisodeLog
from cosil.runs.rundir import RunDir

ROBOTS = ("halfcheetah", "walker", "humanoid", "go1")


def _corners(robot: str) -> list[np.ndarray]:
    env = cosil.envs.make(robot).unwrapped
    return [env.design_space.low, env.default_design, env.design_space.high]


def _robot_pixels(robot: str, design: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Mask of the pixels the robot covers: its frame against the same frame with the robot's
    geoms moved to a hidden geom group (whatever the colours of robot, floor and sky)."""
    env = cosil.envs.make(robot, render_mode="rgb_array", width=size[0], height=size[1])
    env.reset(seed=0, options={"design": design})
    base = env.unwrapped
    shown = base.render().astype(int)
    base.model.geom_group[base.model.geom_bodyid > 0] = 3  # group 3 is off by default
    hidden = base.render().astype(int)
    env.close()
    return np.abs(shown - hidden).max(axis=2) > 12


def _extent(mask: np.ndarray) -> tuple[float, float]:
    """The robot's bounding box in the frame, as fractions of its height and width."""
    ys, xs = np.nonzero(mask)
    h, w = mask.shape
    return (ys.max() - ys.min() + 1) / h, (xs.max() - xs.min() + 1) / w


# ----------------------------------------------------------------------------- the camera
@pytest.mark.parametrize("robot", ROBOTS)
def test_camera_distance_is_fixed_per_robot_not_refit_per_design(robot: str) -> None:
    env = cosil.envs.make(robot, width=640, height=360).unwrapped
    cams = []
    for design in _corners(robot):
        env.reset(seed=0, options={"design": design})
        cams.append(env.camera())
    assert len({c.distance for c in cams}) == 1 and len({c.lookat[2] for c in cams}) == 1
    assert len({(c.azimuth, c.elevation) for c in cams}) == 1
    # Side views of the planar robots (x to the right), three-quarter views of the others.
    assert cams[0].azimuth == (90.0 if env.planar else 135.0)
    # The camera follows the torso along x.
    env.data.qpos[0] += 3.0
    cosil.envs.base.mujoco.mj_forward(env.model, env.data)
    assert env.camera().lookat[0] == pytest.approx(cams[-1].lookat[0] + 3.0)


@pytest.mark.parametrize("robot", ROBOTS)
def test_robot_fills_the_frame_and_longer_limbs_look_longer(robot: str) -> None:
    low, default, high = (_extent(_robot_pixels(robot, d, (320, 180))) for d in _corners(robot))
    assert max(default) > 0.5, default  # most of the frame's height or width
    assert max(low) > 0.15, low  # the smallest design is still visible
    # One scale for all designs: the 2x design stands taller than the default, the 0.2x lower.
    assert high[0] > default[0] + 0.1 and default[0] > low[0] + 0.1, (low, default, high)


def _robot_mask(frame: np.ndarray) -> np.ndarray:
    """Pixels of the cheetah's tan body (the floor is green/white/black, the sky grey)."""
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (r - b > 40) & (r - g > 15)


def test_render_of_two_designs_differs_where_the_legs_are() -> None:
    robot = "halfcheetah"
    stock = cosil.envs.make(robot).unwrapped.default_design.copy()
    short_front = stock.copy()
    short_front[3:6] *= 0.5  # fthigh, fshin, ffoot
    a, b = (
        render_design(robot, d, width=160, height=120, camera_scale=1.0)
        for d in (stock, short_front)
    )
    ma, mb = _robot_mask(a), _robot_mask(b)
    assert ma.sum() > 100 and mb.sum() > 100
    ys, xs = np.nonzero(ma)
    torso_row, centre = np.percentile(ys, 10), xs.mean()
    changed = ma & ~mb  # body pixels of the stock leg that the short leg no longer covers
    cy, cx = np.nonzero(changed)
    assert changed.sum() > 20
    assert cy.mean() > torso_row  # below the torso: legs, not the body
    assert cx.mean() > centre  # on the front (head) side: the front leg that changed


# ----------------------------------------------------------------------------- video
@pytest.mark.parametrize(
    ("robot", "expected"), [("halfcheetah", 1), ("walker", 4), ("humanoid", 2), ("go1", 3)]
)  # control steps of 50, 8, 15 and 10 ms
def test_frame_stride_films_about_30_frames_a_second_in_real_time(robot, expected) -> None:
    dt = cosil.envs.make(robot).unwrapped.dt
    stride = video.frame_stride(dt)
    assert stride == expected
    fps = 1 / (stride * dt)
    # 30 fps within rounding, or every step when the env is slower than 30 Hz (HalfCheetah).
    assert abs(fps - 30) < 4 or (stride == 1 and fps < 30)


@pytest.mark.parametrize(("robot", "fps"), [("walker", 31.25), ("halfcheetah", 20.0)])
def test_video_is_640x360_at_its_real_time_rate(robot: str, fps: float, tmp_path: Path) -> None:
    import imageio.v2 as imageio

    env = cosil.envs.make(robot).unwrapped
    steps = 40
    path = video.record_video(
        robot,
        env.default_design,
        SinePolicy(env.action_space.shape[0]),
        tmp_path / "clip.mp4",
        steps=steps,
    )
    assert path == tmp_path / "clip.mp4"
    with imageio.get_reader(path, format="FFMPEG") as reader:
        meta = reader.get_meta_data()
        frames = [f for f in reader]  # noqa: C416 - list() asks len(), which is inf here
    assert frames[0].shape == (360, 640, 3)
    assert meta["fps"] == pytest.approx(fps, rel=1e-3)
    duration = steps * env.dt  # simulated seconds: the clip plays them in real time
    assert len(frames) == math.ceil(steps / video.frame_stride(env.dt))
    assert abs(len(frames) - duration * fps) < 1
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0  # it moved


def test_video_falls_back_to_gif_when_mp4_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import imageio.v3 as iio

    def broken(*args: object) -> None:
        raise OSError("no ffmpeg")

    monkeypatch.setattr(video, "_write_mp4", broken)
    frames = [np.full((32, 48, 3), 40 * i, np.uint8) for i in range(5)]
    with pytest.warns(RuntimeWarning, match="clip.gif"):
        path = video.write_video(tmp_path / "clip.mp4", frames, fps=10)
    assert path == tmp_path / "clip.gif" and not (tmp_path / "clip.mp4").exists()
    assert iio.imread(path).shape[0] == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.gif"]  # no temp files


# ----------------------------------------------------------------------------- the strip
def _run(path: Path, robot: str, designs: list[np.ndarray]) -> results.RunData:
    """A finished run directory of ``designs``, two episodes each."""
    config = {"robot": robot, "method": "cosil", "seed": 3, "episodes_per_design": 2}
    run = RunDir.create(path, {**config, "score_top_fraction": 0.5})
    t, episode = time.time(), 0
    with EpisodeLog(run.metrics_path) as ep_log, DesignLog(run.designs_path) as d_log:
        for did, design in enumerate(designs):
            for _ in range(2):
                t += 1.0
                ep_log.append(
                    design_id=did,
                    episode=episode,
                    env_return=100.0 * did + 12.34,
                    il_return=0.0,
                    episode_length=10,
                    unstable=False,
                    wall_time=t,
                )
                episode += 1
            d_log.append(did, design, 100.0 * did + 12.34, 2, None, phase="x", wall_time=t)
    run.set_status("completed")
    return results.load_run(path)


class RecordingFigure(Figure):
    made: list[Figure] = []

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        RecordingFigure.made.append(self)


def test_strip_labels_each_design_with_its_score_and_parameters(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    robot = "walker"
    low, default, high = _corners(robot)
    run = _run(tmp_path / "run", robot, [default, high, low])
    RecordingFigure.made = []
    monkeypatch.setattr(strip, "Figure", RecordingFigure)
    out = tmp_path / "strip.png"
    data = strip.plot_design_strip(robot, run, out, tile=(160, 90))
    assert out.is_file() and data["design_ids"] == [0, 1, 2]
    [fig] = RecordingFigure.made
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert titles == data["labels"]
    names = results.robot_space(robot)[0]
    for label, record in zip(titles, run.designs, strict=True):
        assert f"design {record.design_id}" in label
        assert f"score {record.score:.1f}" in label
        for name, value in zip(names, record.design, strict=True):
            assert f"{name} {value:.3g}" in label
    assert "score 112.3" in titles[1] and "torso 0.8" in titles[1]  # the 2x walker
    env = cosil.envs.make(robot, width=160, height=90).unwrapped
    assert data["camera_distance"] == env.camera().distance


def test_a_strip_label_marks_a_bootstrap_design() -> None:
    def record(phase: str) -> results.DesignRecord:
        return results.DesignRecord(3, (0.4, 0.5), 12.0, 12.0, 2, 6, phase, None)

    assert strip.design_label(record("bootstrap"), ["a", "b"]).splitlines()[0] == (
        "design 3  score 12.0 (bootstrap)"
    )
    assert "bootstrap" not in strip.design_label(record("optimised"), ["a", "b"])
