"""How a sweep's jobs run: one fresh Python process per job, on this machine or as Ray tasks.

A *job* is either one co-design run (train it, or resume it from its checkpoints) or the shared
preparation of a group of runs (:func:`cosil.runs.session.prepare_shared`). Both engines
execute a job the same way, :func:`spawn`: a child process that

- is pinned (``sched_setaffinity``) to the job's share of this node's cores before it imports
  anything. XLA sizes its CPU thread pool from the affinity mask and OpenMP/BLAS from
  ``OMP_NUM_THREADS`` and friends, which are set too, so parallel runs never oversubscribe the
  cores. Cores are claimed with one ``flock`` per core (``$TMPDIR/cosil-cores-<uid>/``), handed
  to the child, so they are free again the moment it exits, however it exits;
- gets SIGTERM if the process that launched it dies (``PR_SET_PDEATHSIG``), so an orphan
  checkpoints and stops instead of racing a resumed copy of itself;
- writes its output to the job's log file in the sweep directory.

``LocalEngine`` keeps at most ``parallel`` such children; ``RayEngine`` submits each job as a
Ray task with declared ``num_cpus``/``num_gpus`` that launches the child on the node Ray chose.
The sweep directory must therefore be on a file system every node sees.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from cosil.runs.atomic import TMP_SUFFIX

__all__ = [
    "ENGINES",
    "Job",
    "LocalEngine",
    "Outcome",
    "RayEngine",
    "acquire_cores",
    "execute_job",
    "make_engine",
    "spawn",
    "worker_main",
]

ENGINES = ("local", "ray")
#: Seconds a stopped child gets to checkpoint and exit before it is killed.
STOP_GRACE_S = 300.0

# Run by the child with ``python -c`` so that it executes before ``import cosil`` pulls in
# numpy, MuJoCo and JAX (whose thread pools take the affinity mask at creation).
_BOOT = """\
import os, sys
cpus = os.environ.pop("COSIL_SWEEP_CPUS", "")
if cpus:
    os.sched_setaffinity(0, {int(c) for c in cpus.split(",")})
try:
    import ctypes, signal
    ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
except Exception:
    pass
parent = os.environ.pop("COSIL_SWEEP_PARENT", "")
if parent and str(os.getppid()) != parent:
    sys.exit(75)  # the launcher died before prctl took effect
from cosil.sweep.engines import worker_main
sys.exit(worker_main(sys.argv[1:]))
"""


@dataclasses.dataclass(frozen=True)
class Job:
    """One unit of work: ``kind`` is ``run`` or ``prepare``; ``payload`` is JSON-able."""

    kind: str
    name: str
    attempt: int
    payload: dict[str, Any]
    log_path: str
    result_path: str
    cpus: int = 1
    gpus: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Job:
        return cls(**d)


@dataclasses.dataclass
class Outcome:
    """How a job's process ended. ``returncode`` None: it never ran or its task was lost."""

    returncode: int | None
    wall_time: float
    host: str
    cpus: list[int] | None
    error: str = ""
    stopped: bool = False  #: the sweep asked it to stop

    @property
    def ok(self) -> bool:
        return self.returncode == 0


# ---------------------------------------------------------------------------- cores
def _core_lock_dir() -> Path:
    return Path(tempfile.gettempdir()) / f"cosil-cores-{os.getuid()}"


def acquire_cores(n: int) -> tuple[list[int], list[int]]:
    """Claim ``n`` of this process's allowed cores: ``(cores, lock fds)``, or ``([], [])``
    when fewer than ``n`` are free (the job then runs unpinned, threads still limited)."""
    allowed = sorted(os.sched_getaffinity(0))
    if n >= len(allowed):
        return [], []  # the whole node: pinning would change nothing
    lock_dir = _core_lock_dir()
    lock_dir.mkdir(parents=True, exist_ok=True)
    cores: list[int] = []
    fds: list[int] = []
    for core in allowed:
        fd = os.open(lock_dir / f"core-{core}.lock", os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        cores.append(core)
        fds.append(fd)
        if len(cores) == n:
            return cores, fds
    for fd in fds:
        os.close(fd)
    return [], []


def child_env(job: Job, cores: list[int]) -> dict[str, str]:
    """The environment of a job's process: thread limits, pinning, platform."""
    env = dict(os.environ)
    threads = str(job.cpus)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = threads
    env["PYTHONUNBUFFERED"] = "1"
    env["COSIL_SWEEP_PARENT"] = str(os.getpid())
    if cores:
        env["COSIL_SWEEP_CPUS"] = ",".join(map(str, cores))
    if job.gpus == 0:
        # A CPU job must not grab a GPU that happens to be visible (JAX would take 75% of it).
        env.setdefault("JAX_PLATFORMS", "cpu")
    elif job.gpus < 1:
        env.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")  # GPU shared between runs
    return env


@dataclasses.dataclass
class Running:
    """A launched job's process."""

    job: Job
    proc: subprocess.Popen
    cores: list[int]
    started: float
    log: Any
    stopped: bool = False

    def outcome(self) -> Outcome:
        self.log.close()
        return Outcome(
            returncode=self.proc.returncode,
            wall_time=time.time() - self.started,
            host=socket.gethostname(),
            cpus=self.cores or None,
            stopped=self.stopped,
        )

    def stop(self) -> None:
        """Ask the job to checkpoint and exit (the run's own SIGTERM handling)."""
        self.stopped = True
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(signal.SIGTERM)


def spawn(job: Job) -> Running:
    """Launch the job's process (see the module docstring); returns at once."""
    cores, fds = acquire_cores(job.cpus)
    Path(job.log_path).parent.mkdir(parents=True, exist_ok=True)
    log = open(job.log_path, "ab")  # noqa: SIM115 - closed by Running.outcome
    try:
        head = f"# {time.strftime('%Y-%m-%d %H:%M:%S')} {job.kind} {job.name} attempt {job.attempt}"
        head += f" on {socket.gethostname()} cores {cores or 'unpinned'}\n"
        log.write(head.encode())
        log.flush()
        proc = subprocess.Popen(
            [sys.executable, "-c", _BOOT, json.dumps(job.to_dict())],
            env=child_env(job, cores),
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            pass_fds=fds,  # the child holds the core locks for as long as it lives
        )
    except BaseException:
        log.close()
        raise
    finally:
        for fd in fds:
            os.close(fd)
    return Running(job, proc, cores, time.time(), log)


def execute_job(job: Job) -> Outcome:
    """Run ``job`` to the end in a child process (what a Ray task does)."""
    running = spawn(job)
    try:
        running.proc.wait()
    except BaseException:  # Ray's cancel arrives as KeyboardInterrupt: stop the run cleanly
        running.stop()
        try:
            running.proc.wait(timeout=STOP_GRACE_S)
        except subprocess.TimeoutExpired:
            running.proc.kill()
            running.proc.wait()
        running.log.close()
        raise
    return running.outcome()


# --------------------------------------------------------------------------- engines
class LocalEngine:
    """At most ``parallel`` jobs at a time, each its own process on this machine."""

    name = "local"

    def __init__(self, parallel: int) -> None:
        self.parallel = parallel
        self.running: dict[str, Running] = {}

    def describe(self) -> str:
        return f"local, {self.parallel} workers"

    def capacity(self) -> int:
        return self.parallel - len(self.running)

    def inflight(self) -> int:
        return len(self.running)

    def submit(self, job: Job) -> None:
        self.running[job.name] = spawn(job)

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
    """Each job a Ray task on the cluster at ``address`` (or a local Ray instance)."""

    name = "ray"

    def __init__(self, address: str | None, parallel: int | None, local_cpus: int) -> None:
        try:
            import ray
        except ImportError as exc:
            raise ValueError(
                "engine = 'ray' needs Ray, which is not installed; install it with "
                "`pip install 'cosil[ray]'` or choose engine local"
            ) from exc
        self.ray = ray
        address = address or os.environ.get("RAY_ADDRESS") or None
        try:
            if address:
                ray.init(address=address, log_to_driver=False, logging_level="WARNING")
            else:
                ray.init(
                    num_cpus=local_cpus,
                    include_dashboard=False,
                    log_to_driver=False,
                    logging_level="WARNING",
                    _node_ip_address="127.0.0.1",  # a private instance: loopback only
                )
        except (ConnectionError, RuntimeError, TimeoutError) as exc:
            where = f"the Ray cluster at {address}" if address else "a local Ray instance"
            raise ValueError(f"address: cannot connect to {where}: {exc}") from exc
        self.address = address
        self.parallel = parallel
        self.refs: dict[Any, Job] = {}
        self.remote = ray.remote(_ray_task)

    def describe(self) -> str:
        res = self.ray.cluster_resources()
        where = self.address or "a local Ray instance"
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


def make_engine(
    engine: str, parallel: int | None, address: str | None, local_cpus: int
) -> LocalEngine | RayEngine:
    if engine == "local":
        return LocalEngine(parallel or 1)
    return RayEngine(address, parallel, local_cpus)


# ---------------------------------------------------------------------------- child
def _clear_unstarted(path: Path) -> None:
    """Remove what a run killed inside ``RunDir.create`` left (no episode was run)."""
    allowed = {"config.json", "status", ".write-test"}
    for p in sorted(path.rglob("*"), reverse=True):
        if p.is_dir():
            p.rmdir()  # fails if anything unexpected is inside: never delete real results
        elif p.parent == path and (p.name in allowed or p.name.endswith(TMP_SUFFIX)):
            p.unlink()
        else:
            raise RuntimeError(f"{path}: unexpected {p} in an unstarted run directory")


def _forget_uncheckpointed_rows(path: Path) -> None:
    """Without a valid checkpoint the run restarts from episode 0: drop the rows the killed
    attempt logged, or ``resume`` would append a second copy of them."""
    from cosil.runs.checkpoint import CheckpointManager
    from cosil.runs.metrics import DesignLog, EpisodeLog

    manager = CheckpointManager(path)
    if manager.list_checkpoints() and manager.load_latest() is not None:
        return
    for log_class, name in ((EpisodeLog, "metrics.csv"), (DesignLog, "designs.jsonl")):
        if (path / name).exists():
            log = log_class(path / name)
            log.truncate_to(0)
            log.close()


def run_dir_state(path: Path) -> str:
    """``new`` (absent, or never started), ``completed``, ``resumable`` or ``foreign``."""
    if not path.exists():
        return "new"
    files = [p for p in path.rglob("*") if p.is_file()]
    if not (path / "config.json").is_file():
        return "foreign" if files else "new"
    status = (path / "status").read_text().split("\n", 1)[0] if (path / "status").is_file() else ""
    if status == "completed":
        return "completed"
    unstarted = {"config.json", "status", ".write-test"}
    if not (path / "meta.json").is_file() and all(
        p.parent == path and (p.name in unstarted or p.name.endswith(TMP_SUFFIX)) for p in files
    ):
        return "new"  # killed inside RunDir.create
    return "resumable"


def _run(payload: dict[str, Any]) -> str:
    from cosil.coadapt.config import CoDesignConfig
    from cosil.runs.session import resume, train

    path = Path(payload["run_dir"])
    state = run_dir_state(path)
    if state == "completed":
        return "already completed"
    if state == "foreign":
        raise RuntimeError(f"{path} holds files but no config.json; it is not a cosil run")
    if state == "new":
        if path.exists():
            _clear_unstarted(path)
        train(CoDesignConfig.from_dict(payload["config"]), path, interactive=False)
        return "trained"
    _forget_uncheckpointed_rows(path)
    resume(path, interactive=False)
    return "resumed"


def _prepare(payload: dict[str, Any]) -> list[str]:
    from cosil.coadapt.config import CoDesignConfig
    from cosil.runs.session import prepare_shared

    paths: list[str] = []
    for values in payload["configs"]:
        # One call per distinct config of the group, in turn: whatever the first computes,
        # the others find in the cache.
        for p in prepare_shared(CoDesignConfig.from_dict(values)):
            if p not in paths:
                paths.append(p)
    return paths


def worker_main(argv: list[str]) -> int:
    """Entry of a job's child process: ``argv[0]`` is the job as JSON."""
    from cosil.runs.atomic import atomic_write_json

    job = Job.from_dict(json.loads(argv[0]))
    start = time.time()
    result: dict[str, Any] = {"kind": job.kind, "name": job.name, "attempt": job.attempt}
    if job.kind == "run":
        result["action"] = _run(job.payload)
    elif job.kind == "prepare":
        result["paths"] = _prepare(job.payload)
    else:
        raise ValueError(f"job kind = {job.kind!r}; allowed: run, prepare")
    result["wall_time"] = time.time() - start
    Path(job.result_path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(job.result_path, result)
    print(f"# done: {json.dumps(result)}", flush=True)
    return 0
