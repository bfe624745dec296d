"""The device check (benchmarks/device_check.sh) runs unchanged on a CPU machine, in its small
mode, and gives every figure the GPU run will give."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIGURES = (
    "sac_updates_per_s",
    "cosil_updates_per_s",
    "coadapt_episode_s",
    "cosil_episode_s",
    "pso_step_s",
)


@pytest.mark.slow
def test_device_check_runs_on_cpu_and_reports_every_figure(tmp_path):
    env = dict(os.environ, PYTHON=sys.executable, JAX_PLATFORMS="cpu")
    env["JAX_COMPILATION_CACHE_DIR"] = str(tmp_path / "jax-cache")  # its own: a cold start
    proc = subprocess.run(
        ["bash", str(ROOT / "benchmarks" / "device_check.sh")],
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,  # a guard against a hang (about a minute alone on 2 cores)
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["errors"] == {}
    assert out["mode"] == "small"  # picked by itself: no GPU here
    assert out["device"].startswith("cpu:")
    assert out["jax"].count(".") >= 1
    for key in FIGURES:
        assert isinstance(out[key], int | float) and out[key] > 0, (key, out[key])
    assert set(out["concurrent"]) == {"1", "2"}
    for k, rates in out["concurrent"].items():
        assert rates["env_steps_per_s"] > 0 and rates["per_run_env_steps_per_s"] > 0, k
        assert all(math.isfinite(v) for v in rates.values())
    # Steps over the union of the timed windows: never more than the sum of each run's own rate.
    two = out["concurrent"]["2"]
    assert two["env_steps_per_s"] <= 2.05 * two["per_run_env_steps_per_s"]
    assert set(out["stage_s"]) == {"update", "episode", "pso", "concurrent_1", "concurrent_2"}
