"""The design box of a run (``--design-bounds``): the paper's [0.2x, 2x] by default, the
authors' [0.5x, 2x] as an option; it reaches the environment the run trains, the cache keys,
the design checks and the report's bounds."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_report import fabricate_run

import cosil
from cosil.analysis import report, results
from cosil.analysis.discovery import load_runs
from cosil.coadapt.learner import make_env
from cosil.coadapt.presets import make_config
from cosil.runs.cache import key_fields
from cosil.runs.lifecycle import train


def test_the_box_reaches_the_environment_and_the_cache_keys() -> None:
    stock = np.asarray(cosil.envs.make("walker").unwrapped.default_design)
    env = make_env(make_config("walker", "cosil", design_bounds=(0.5, 2.0)))
    np.testing.assert_allclose(env.design_space.low, 0.5 * stock)
    np.testing.assert_allclose(env.design_space.high, 2.0 * stock)
    paper = make_env(make_config("walker", "cosil")).design_space
    np.testing.assert_allclose(paper.low, 0.2 * stock)
    # Go1's paper box is Appendix F's absolute one: the default passes through unchanged
    from cosil.envs.go1 import DESIGN_HIGH, DESIGN_LOW

    go1 = make_env(make_config("go1", "cosil")).design_space
    np.testing.assert_allclose(go1.low, DESIGN_LOW)
    np.testing.assert_allclose(go1.high, DESIGN_HIGH)
    # the expert trains on a design drawn from the box, the bootstrap designs are drawn from it
    assert "design_bounds" in key_fields("expert") and "design_bounds" in key_fields("bootstrap")


@pytest.mark.parametrize(
    ("robot", "box", "expected"),
    [
        ("walker", (0.5, 0.9), r"design_bounds = \(0.5, 0.9\) is not allowed; it must be LOW HIGH"),
        ("walker", (0.0, 2.0), r"design_bounds = \(0.0, 2.0\) is not allowed; it must be two"),
        ("walker", (0.5,), r"design_bounds = \(0.5,\) is not allowed; it must hold 2 values"),
        ("go1", (0.5, 2.0), "Go1's design box is Appendix F's absolute box"),
    ],
)
def test_a_box_that_cannot_be_is_refused(robot, box, expected) -> None:
    with pytest.raises(ValueError, match=expected):
        make_env(make_config(robot, "cosil", design_bounds=box))


def test_a_run_trains_only_designs_inside_its_box(tmp_path) -> None:
    config = make_config("walker", "coadapt", "smoke", design_bounds=(0.5, 2.0), designs=3,
                         cache_dir=str(tmp_path / "cache"))  # fmt: skip
    train(config, tmp_path / "run", interactive=False)
    stock = np.asarray(cosil.envs.make("walker").unwrapped.default_design)
    lines = (tmp_path / "run" / "designs.jsonl").read_text().splitlines()
    designs = np.asarray([json.loads(line)["design"] for line in lines])
    assert len(designs) == 4
    assert np.all(designs >= 0.5 * stock - 1e-9) and np.all(designs <= 2.0 * stock + 1e-9)
    assert np.any(designs < 0.6 * stock) or np.any(designs > 1.5 * stock)  # not all at stock
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["design_bounds"] == [0.5, 2.0]


def test_the_report_draws_each_tasks_own_box(tmp_path) -> None:
    fabricate_run(tmp_path / "runs" / "paper", "cosil", 0, 2)
    fabricate_run(tmp_path / "runs" / "authors", "cosil", 1, 2, design_bounds=[0.5, 2.0])
    tasks = {t.label: t for t in results.group_runs(load_runs([tmp_path / "runs"])[0])}
    assert len(tasks) == 2  # different boxes: different tasks
    stock = np.asarray(cosil.envs.make("halfcheetah").unwrapped.default_design)
    for task in tasks.values():
        box = results.design_bounds(task)
        _, (low, high), _, note = results.robot_space(task.robot, box)
        assert note == "" and np.allclose(low, box[0] * stock) and np.allclose(high, 2 * stock)
    assert sorted(results.design_bounds(t) for t in tasks.values()) == [(0.2, 2.0), (0.5, 2.0)]
    built = report.build_report([tmp_path / "runs"], tmp_path / "out", strips=False,
                                videos=False, bootstrap_reps=50)  # fmt: skip
    assert len(built.data["tasks"]) == 2
