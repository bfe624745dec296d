"""Where a sweep's jobs run: one fresh Python process per job (:func:`cosil.sweep.spawn.spawn`),
on this machine or as Ray tasks.

``LocalEngine`` keeps at most ``parallel`` such children, which share this machine's GPU;
``RayEngine`` submits each job as a Ray task with declared ``num_cpus``/``num_gpus`` that
launches the child on the node Ray chose.
The sweep directory must therefore be on a file system every node sees.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from typing import Any

from cosil.envs import ROBOT_MODULES_ENV
from cosil.sweep.jobs import Job, Outcome
from cosil.sweep.spawn import Running, execute_job, spawn

__all__ = ["ENGINES", "LocalEngine", "RayEngine", "make_engine"]

ENGINES = ("local", "ray")


class LocalEngine:
    """At most ``parallel`` jobs at a time, each its own process on this machine."""

    name = "local"

    def __init__(self, parallel: int) -> None:
        self.parallel = parallel
        self.running: dict[str, Running] = {}

    def describe(self) -> str:
        return f"local, {self.parallel} worker{'s' * (self.parallel != 1)}"

    def capacity(self) -> int:
        return self.parallel - len(self.running)

    def inflight(self) -> int:
        return len(self.running)

    def submit(self, job: Job) -> None:
        self.running[job.name] = spawn(job, workers=self.parallel)  # K runs share the GPU

    def wait(self, timeout: float) -> list[tuple[Job, Outcome]]:
        """Jobs finished within ``timeout`` seconds (possibly none)."""
        deadline = time.monotonic() + timeout
        while True:
            done = [r for r in self.running.values() if r.proc.poll() is not None]
            if done or time.monotonic() >= deadline or not self.running:
                break
            time.sleep(0.1)
        for r in done:
            del self.running[r.job.name]
        return [(r.job, r.outcome()) for r in done]

    def stop(self) -> None:
        for r in self.running.values():
            r.stop()

    def kill(self) -> None:
        for r in self.running.values():
            with contextlib.suppress(ProcessLookupError):
                r.proc.kill()

    def close(self) -> None:
        pass


def _ray_task(job: dict[str, Any]) -> dict[str, Any]:
    """The Ray task: run the job in a child process on this node; the outcome as a dict."""
    return dataclasses.asdict(execute_job(Job.from_dict(job)))


class RayEngine:
    """Each job a Ray task on the cluster at ``address`` (or ``$RAY_ADDRESS``): a cluster
    the user started and secured; none given is an error (cosil never starts one)."""

    name = "ray"

    def __init__(self, address: str | None, parallel: int | None) -> None:
        try:
            import ray
        except ImportError as exc:
            raise ValueError(
                "engine = 'ray' needs Ray, which is not installed; install it with "
                "`pip install -e '.[ray]'` in the cosil clone, or choose engine local"
            ) from exc
        self.ray = ray
        address = address or os.environ.get("RAY_ADDRESS") or None
        if not address:
            # Ray's processes listen on every network interface (2.61: even with a loopback
            # node address), so cosil never starts a Ray instance of its own.
            raise ValueError(
                "engine = 'ray' needs a Ray cluster you started and secured: give --address "
                "HEAD_IP:PORT (or set RAY_ADDRESS); on one machine use --engine local"
            )
        try:
            ray.init(address=address, log_to_driver=False, logging_level="WARNING")
        except (ConnectionError, RuntimeError, TimeoutError) as exc:
            raise ValueError(
                f"address: cannot connect to the Ray cluster at {address}: {exc}"
            ) from exc
        self.address = address
        self.parallel = parallel
        self.refs: dict[Any, Job] = {}
        modules = os.environ.get(ROBOT_MODULES_ENV)  # robot modules: on every node's path
        env = {"env_vars": {ROBOT_MODULES_ENV: modules}} if modules else None
        self.remote = ray.remote(runtime_env=env)(_ray_task) if env else ray.remote(_ray_task)

    def describe(self) -> str:
        res = self.ray.cluster_resources()
        where = self.address
        return (
            f"ray at {where}: {len(self.ray.nodes())} node(s), {res.get('CPU', 0):g} CPUs, "
            f"{res.get('GPU', 0):g} GPUs"
        )

    def capacity(self) -> int:
        # Without --parallel, everything is submitted and Ray queues what does not fit.
        if self.parallel is None:
            return 1 << 30
        return self.parallel - len(self.refs)

    def inflight(self) -> int:
        return len(self.refs)

    def submit(self, job: Job) -> None:
        ref = self.remote.options(
            num_cpus=job.cpus,
            num_gpus=job.gpus,
            max_retries=0,  # the sweep's own retry limit applies, and it is recorded
            retry_exceptions=False,
            name=f"cosil-{job.kind}-{job.name}",
        ).remote(job.to_dict())
        self.refs[ref] = job

    def wait(self, timeout: float) -> list[tuple[Job, Outcome]]:
        if not self.refs:
            return []
        ready, _ = self.ray.wait(list(self.refs), num_returns=len(self.refs), timeout=timeout)
        out = []
        for ref in ready:
            job = self.refs.pop(ref)
            try:
                outcome = Outcome(**self.ray.get(ref))
            except Exception as exc:  # noqa: BLE001 - lost node, cancelled task, ...
                outcome = Outcome(None, 0.0, "?", None, error=f"{type(exc).__name__}: {exc}")
            out.append((job, outcome))
        return out

    def stop(self) -> None:
        for ref in self.refs:
            with contextlib.suppress(Exception):
                self.ray.cancel(ref)  # KeyboardInterrupt in the task: it stops its run

    def kill(self) -> None:
        for ref in self.refs:
            with contextlib.suppress(Exception):
                self.ray.cancel(ref, force=True)

    def close(self) -> None:
        self.ray.shutdown()


def make_engine(engine: str, parallel: int | None, address: str | None) -> LocalEngine | RayEngine:
    if engine == "local":
        return LocalEngine(parallel or 1)
    return RayEngine(address, parallel)
