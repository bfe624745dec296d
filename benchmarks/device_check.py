"""The device check: the accelerator figures in one run, one JSON line at the end.

Run it through ``benchmarks/device_check.sh`` (which installs the carried wheels first). Stages:

- ``update``: SAC and CoSIL updates/s (``update_throughput.py``'s updates, K per call);
- ``episode``: seconds of one Co-Adaptation and one CoSIL HalfCheetah training episode, one
  update a step (``coadapt_episode.py``'s run, after a warm-up episode that compiles);
- ``pso``: one PSO design step (``pso_step.py``; paper size 700 x 250 x 32);
- ``concurrent``: aggregate env steps/s of K runs at once, each its own process pinned to its
  share of the cores, with the sweep's GPU sharing (no preallocation, 0.9 / K of the memory);
  aggregate = total timed steps / (last end - first start), compilation excluded (every worker
  warms up, then all start together).

With a GPU the sizes are the paper's and K = 1, 4, 8 (about 6 minutes on an H100); without one
(or with ``--small``) everything is cut down (32-unit networks, 20-step episodes) and K = 1, 2,
so CI runs it in about a minute on two cores. A failing stage is recorded under ``errors`` and
the others still run (exit code 1); ``--stages`` reruns a subset.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent

# Sizes: the paper's on a GPU, a token amount on CPU (CI exercises the code path, not speed).
SIZES: dict[str, dict[str, Any]] = {
    "full": {
        "k": 50,
        "calls": 6,
        "repeats": 3,
        "buffer": 100_000,
        "episode_steps": 1000,
        "pso": (700, 250, 32),
        "concurrency": (1, 4, 8),
        "worker_episodes": 1,
    },
    "small": {  # the code paths only: on CPU the suite's runs compile more than they run
        "k": 4,
        "calls": 2,
        "repeats": 2,
        "buffer": 5000,
        "episode_steps": 20,
        "pso": (40, 10, 4),
        "concurrency": (1, 2),
        "worker_episodes": 1,
        # 32-unit networks: at the paper's 256 an update on CPU costs ~100x a small one
        "net": {"hidden_sizes": (32, 32), "batch_size": 32},
    },
}
WORKER_TIMEOUT_S = 400.0
STAGES = ("update", "episode", "pso", "concurrent")


def log(message: str) -> None:
    print(f"[device_check {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def share_gpu(env: dict[str, str], k: int) -> dict[str, str]:
    """What ``cosil sweep --parallel K`` gives each worker (cosil.sweep.spawn.child_env)."""
    env.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    env.setdefault("XLA_PYTHON_CLIENT_MEM_FRACTION", f"{0.9 / k:.3f}")
    return env


def update_rates(size: dict[str, Any]) -> dict[str, float]:
    import jax
    import numpy as np
    from update_throughput import cosil_case, make_buffer, make_demos, sac_case

    rng, key, k = np.random.default_rng(0), jax.random.PRNGKey(0), size["k"]
    buf = make_buffer(rng, size["buffer"])
    out = {}
    for name, (step, _flops) in (
        ("sac", sac_case(buf, rng, key, k, size.get("net"))),
        ("cosil", cosil_case(buf, make_demos(rng), rng, key, k, size.get("net"))),
    ):
        jax.block_until_ready(step())  # compile
        rates = []
        for _ in range(size["repeats"]):
            t = time.perf_counter()
            for _ in range(size["calls"]):
                m = step()
            jax.block_until_ready(m)
            rates.append(size["calls"] * k / (time.perf_counter() - t))
        out[f"{name}_updates_per_s"] = round(statistics.median(rates), 1)
    return out


def episode_times(size: dict[str, Any]) -> dict[str, float]:
    from coadapt_episode import episode_seconds, setup

    out: dict[str, float] = {}
    for method in ("coadapt", "cosil"):
        run = setup(method, max_episode_steps=size["episode_steps"], **run_net(size))
        seconds, _parts = episode_seconds(run, repeats=1)
        out[f"{method}_episode_s"] = round(seconds, 3)
    return out


def pso_time(size: dict[str, Any]) -> dict[str, float]:
    from pso_step import pso_seconds

    particles, iterations, states = size["pso"]
    res = pso_seconds(particles, iterations, states)
    return {"pso_step_s": res["pso_step_s"], "pso_compile_s": res["compile_s"]}


def run_net(size: dict[str, Any]) -> dict[str, Any]:
    """The size's network fields as a run's config fields (the SAIL critic's the same, as in
    the update stage's :func:`update_throughput.cosil_case`)."""
    net = size.get("net", {})
    names = {"hidden_sizes": "sail_hidden_sizes", "batch_size": "sail_batch_size"}
    return net | {names[k]: v for k, v in net.items()}


def worker(method: str, mode: str) -> None:
    """One of the concurrent runs: warm up, say ready, wait for the start, train, report."""
    cpus = os.environ.pop("COSIL_CHECK_CPUS", "")
    if cpus:  # before JAX starts: XLA sizes its CPU thread pool from the affinity mask
        os.sched_setaffinity(0, {int(c) for c in cpus.split(",")})
    from coadapt_episode import setup, train_episode

    size = SIZES[mode]
    episodes = size["worker_episodes"]
    run = setup(method, max_episode_steps=size["episode_steps"], **run_net(size))
    train_episode(run)  # compiles (or loads the shared compilation cache)
    print("ready", flush=True)
    sys.stdin.readline()
    steps0, start = run.individual.steps, time.time()
    for _ in range(episodes):
        train_episode(run)
    end = time.time()
    print(json.dumps({"steps": run.individual.steps - steps0, "start": start, "end": end}))


def concurrent_rate(k: int, mode: str) -> dict[str, float]:
    """Aggregate env steps/s of ``k`` co-adaptation runs started together."""
    cores = sorted(os.sched_getaffinity(0))
    per = max(1, len(cores) // k)
    args = ["--worker", "coadapt", mode]
    procs = []
    for i in range(k):
        env = share_gpu(dict(os.environ), k)
        env |= {v: str(per) for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
        if len(cores) >= k:
            env["COSIL_CHECK_CPUS"] = ",".join(map(str, cores[i * per : (i + 1) * per]))
        procs.append(
            subprocess.Popen(
                [sys.executable, str(HERE / "device_check.py"), *args],
                env=env,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
            )
        )
    try:
        for p in procs:  # every worker compiled: start them all at once
            if not _read_until(p, "ready"):
                raise RuntimeError(f"a worker exited with {p.wait()} before it was ready")
        for p in procs:
            p.stdin.write("go\n")
            p.stdin.flush()
        reports = []
        for p in procs:
            out, _ = p.communicate(timeout=WORKER_TIMEOUT_S)
            if p.returncode:
                raise RuntimeError(f"a worker exited with {p.returncode}")
            reports.append(json.loads(out.strip().splitlines()[-1]))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    wall = max(r["end"] for r in reports) - min(r["start"] for r in reports)
    steps = sum(r["steps"] for r in reports)
    per_run = statistics.mean(r["steps"] / (r["end"] - r["start"]) for r in reports)
    return {"env_steps_per_s": round(steps / wall, 1), "per_run_env_steps_per_s": round(per_run, 1)}


def _read_until(proc: subprocess.Popen, word: str) -> bool:
    return any(line.strip() == word for line in proc.stdout)  # stops at the first match


def run_stage(name: str, fn, out: dict[str, Any], errors: dict[str, str], stage_s: dict) -> None:
    log(f"{name} ...")
    t = time.perf_counter()
    try:
        out.update(fn())
    except Exception as exc:  # noqa: BLE001 - the other stages still give their figures
        traceback.print_exc()
        errors[name] = f"{type(exc).__name__}: {exc}"
    stage_s[name] = round(time.perf_counter() - t, 1)
    log(f"{name} done in {stage_s[name]} s")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--small", action="store_true", help="CPU sizes even on a GPU")
    p.add_argument(
        "--stages",
        default=",".join(STAGES),
        help=f"comma-separated subset of {','.join(STAGES)} (to rerun one that failed)",
    )
    p.add_argument("--worker", nargs=2, metavar=("METHOD", "MODE"), help="internal")
    args = p.parse_args()
    if args.worker:
        worker(args.worker[0], args.worker[1])
        return 0
    stages = set(args.stages.split(","))
    if stages - set(STAGES):
        p.error(f"--stages: {sorted(stages - set(STAGES))} unknown; choose from {STAGES}")
    # The concurrent runs share the GPU with this process: it must not preallocate it; and
    # they load what this process compiled from one persistent cache.
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", tempfile.mkdtemp(prefix="cosil-check-"))
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    import warnings

    import jax
    from peak import device_info

    warnings.filterwarnings("ignore")
    gpu = jax.devices()[0].platform == "gpu"
    mode = "full" if gpu and not args.small else "small"
    size = SIZES[mode]
    out: dict[str, Any] = device_info() | {"mode": mode}
    log(f"{out['device']} jax {out['jax']}: {mode} sizes")
    errors: dict[str, str] = {}
    stage_s: dict[str, float] = {}
    t0 = time.perf_counter()
    for name, fn in (("update", update_rates), ("episode", episode_times), ("pso", pso_time)):
        if name in stages:
            run_stage(name, lambda fn=fn: fn(size), out, errors, stage_s)
    rates: dict[str, dict[str, float]] = {}
    for k in size["concurrency"] if "concurrent" in stages else ():
        stage = lambda k=k: {str(k): concurrent_rate(k, mode)}  # noqa: E731
        run_stage(f"concurrent_{k}", stage, rates, errors, stage_s)
    out["concurrent"] = rates
    out |= {
        "episode_steps": size["episode_steps"],
        "pso_size": list(size["pso"]),
        "updates_per_call": size["k"],
        "networks": size.get("net", "paper"),
        "stage_s": stage_s,
        "wall_s": round(time.perf_counter() - t0, 1),
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "errors": errors,
    }
    print(json.dumps(out), flush=True)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
