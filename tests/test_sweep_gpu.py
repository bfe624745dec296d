"""Many runs per GPU: the environment each sweep worker gets (cosil.sweep.spawn.child_env)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from cosil.sweep import engines, spawn
from cosil.sweep.jobs import Job

GPU_VARS = (
    "XLA_PYTHON_CLIENT_PREALLOCATE",
    "XLA_PYTHON_CLIENT_MEM_FRACTION",
    "JAX_PLATFORMS",
    "CUDA_VISIBLE_DEVICES",
)


def job(gpus: float = 0.0) -> Job:
    return Job("run", "walker-cosil-seed0", 1, {}, "/tmp/x.log", "/tmp/x.json", 1, gpus)


@pytest.fixture
def clean_env(monkeypatch):
    """No GPU variable set by the user (or by the CI machine)."""
    for var in GPU_VARS:
        monkeypatch.delenv(var, raising=False)
    return monkeypatch


@pytest.mark.parametrize("k", [1, 4, 8])
def test_k_local_workers_each_get_a_bit_under_a_kth_of_the_gpu(clean_env, k):
    env = spawn.child_env(job(), [], workers=k)
    assert env["XLA_PYTHON_CLIENT_PREALLOCATE"] == "false"
    assert env["XLA_PYTHON_CLIENT_MEM_FRACTION"] == {1: "0.900", 4: "0.225", 8: "0.113"}[k]
    assert k * float(env["XLA_PYTHON_CLIENT_MEM_FRACTION"]) < 0.95  # headroom left over
    # The GPU stays visible to every worker: no platform forced, no device hidden.
    assert "JAX_PLATFORMS" not in env
    assert "CUDA_VISIBLE_DEVICES" not in env


def test_user_set_values_are_kept(clean_env):
    clean_env.setenv("XLA_PYTHON_CLIENT_PREALLOCATE", "true")
    clean_env.setenv("XLA_PYTHON_CLIENT_MEM_FRACTION", "0.5")
    clean_env.setenv("CUDA_VISIBLE_DEVICES", "1")
    clean_env.setenv("JAX_PLATFORMS", "cpu")
    env = spawn.child_env(job(), [], workers=4)
    assert env["XLA_PYTHON_CLIENT_PREALLOCATE"] == "true"
    assert env["XLA_PYTHON_CLIENT_MEM_FRACTION"] == "0.5"
    assert env["CUDA_VISIBLE_DEVICES"] == "1"
    assert env["JAX_PLATFORMS"] == "cpu"


def test_ray_tasks_follow_their_declared_gpus(clean_env):
    cpu = spawn.child_env(job(gpus=0.0), [])
    assert cpu["JAX_PLATFORMS"] == "cpu"  # Ray gave it no GPU: it must not take one
    assert "XLA_PYTHON_CLIENT_MEM_FRACTION" not in cpu
    quarter = spawn.child_env(job(gpus=0.25), [])
    assert quarter["XLA_PYTHON_CLIENT_PREALLOCATE"] == "false"
    assert quarter["XLA_PYTHON_CLIENT_MEM_FRACTION"] == "0.225"
    assert "JAX_PLATFORMS" not in quarter
    whole = spawn.child_env(job(gpus=1.0), [])
    assert not {"JAX_PLATFORMS", "XLA_PYTHON_CLIENT_MEM_FRACTION"} & set(whole)


def test_local_engine_tells_each_worker_how_many_share_the_gpu(monkeypatch):
    seen = []
    monkeypatch.setattr(engines, "spawn", lambda j, workers=None: seen.append(workers))
    engine = engines.LocalEngine(parallel=4)
    engine.submit(job())
    engine.submit(Job("run", "b", 1, {}, "/tmp/b.log", "/tmp/b.json"))
    assert seen == [4, 4]


def test_a_worker_environment_still_runs_jax_on_a_cpu_machine(clean_env):
    """The memory variables must not break JAX where there is no GPU (CI, laptops)."""
    env = spawn.child_env(job(), [], workers=8)
    env["JAX_PLATFORMS"] = "cpu"  # this test machine: do not probe for a GPU plugin
    code = (
        "import json, os, jax, jax.numpy as jnp; "
        "print(json.dumps([float(jnp.arange(4.0).sum()), "
        "os.environ['XLA_PYTHON_CLIENT_MEM_FRACTION']]))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.splitlines()[-1]) == [6.0, "0.113"]
