"""How a job's process is launched, by either engine: :func:`spawn`, a child process that

- is pinned (``sched_setaffinity``) to the job's share of this node's cores before it imports
  anything. XLA sizes its CPU thread pool from the affinity mask and OpenMP/BLAS from
  ``OMP_NUM_THREADS`` and friends, which are set too, so parallel runs never oversubscribe the
  cores. Cores are claimed with one ``flock`` per core (``$TMPDIR/cosil-cores-<uid>/``), handed
  to the child, so they are free again the moment it exits, however it exits; a lock folder
  that is not this user's alone (a link, another owner, writable by others) is not used: the
  jobs then run unpinned;
- gets SIGTERM if the process that launched it dies (``PR_SET_PDEATHSIG``), so an orphan
  checkpoints and stops instead of racing a resumed copy of itself;
- shares the GPU: the local engine's K workers each get a bit under 1/K of its memory, allocated
  on demand (:func:`child_env`);
- writes its output to the job's log file in the sweep directory;
- runs :func:`cosil.sweep.worker.worker_main`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import fcntl
import importlib.machinery
import json
import logging
import os
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from cosil.runs.atomic import open_nofollow
from cosil.runs.files import check_dir
from cosil.sweep.jobs import STOP_GRACE_S, Job, Outcome

__all__ = [
    "Running",
    "acquire_cores",
    "child_env",
    "execute_job",
    "gpu_share",
    "spawn",
    "unreachable_robot_modules",
]

_log = logging.getLogger(__name__)
_WARNED: set[tuple[str, str]] = set()  # (folder, reason) already warned of

# Run by the child with ``python -P -c`` so that it executes before ``import cosil`` pulls in
# numpy, MuJoCo and JAX (whose thread pools take the affinity mask at creation). ``-P``: the
# working directory is not put first on sys.path, so a ``ctypes.py`` planted where the user
# runs ``cosil sweep`` is never imported.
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
root = os.environ.pop("COSIL_SWEEP_ROOT", "")
if root and root not in sys.path:
    sys.path.insert(0, root)  # the launcher's own cosil (an uninstalled checkout), none other
from cosil.sweep.worker import worker_main
sys.exit(worker_main(sys.argv[1:]))
"""


def _core_lock_dir() -> Path:
    return Path(tempfile.gettempdir()) / f"cosil-cores-{os.getuid()}"


def _foreign(st: os.stat_result) -> str:
    """Why a core-lock folder is not safe to use (another user could plant links in it or hold
    its locks), or ``""``."""
    if not stat.S_ISDIR(st.st_mode):
        return "it is not a directory"
    if st.st_uid != os.getuid():
        return f"it belongs to uid {st.st_uid}, not to this user (uid {os.getuid()})"
    if st.st_mode & 0o022:
        return f"its mode {stat.S_IMODE(st.st_mode):o} lets other users write in it"
    return ""


def _unpinned(path: Path, why: str) -> None:
    """Warn (once per folder and reason) that jobs run without core pinning."""
    if (str(path), why) not in _WARNED:
        _WARNED.add((str(path), why))
        _log.warning(f"{path}: not used for core locks ({why}); jobs run without core pinning")


def _open_lock_dir() -> int | None:
    """The core-lock folder, made (mode 0700) if missing and opened without following a link:
    a descriptor, or None (with a warning) where it is not this user's alone."""
    path = _core_lock_dir()
    try:
        with contextlib.suppress(FileExistsError):
            os.mkdir(path, 0o700)
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError as exc:
        if os.path.islink(path):
            _unpinned(path, "it is a symbolic link")
        elif exc.errno == errno.ENOTDIR:
            _unpinned(path, "it is not a directory")
        else:
            _unpinned(path, f"it cannot be made or opened: {exc.strerror}")
        return None
    st = os.fstat(fd)  # of what was opened: no swap between a check and the use
    if stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and st.st_mode & 0o022:
        with contextlib.suppress(OSError):  # ours, made under a umask such as 002: private again
            os.fchmod(fd, 0o700)
        st = os.fstat(fd)
    why = _foreign(st)
    if why:
        os.close(fd)
        _unpinned(path, why)
        return None
    return fd


def acquire_cores(n: int) -> tuple[list[int], list[int]]:
    """Claim ``n`` of this process's allowed cores: ``(cores, lock fds)``, or ``([], [])``
    when fewer than ``n`` are free (the job then runs unpinned, threads still limited), or when
    the lock folder is not safe to use."""
    allowed = sorted(os.sched_getaffinity(0))
    if n >= len(allowed):
        return [], []  # the whole node: pinning would change nothing
    dir_fd = _open_lock_dir()
    if dir_fd is None:
        return [], []
    cores: list[int] = []
    fds: list[int] = []
    try:
        for core in allowed:
            name = f"core-{core}.lock"
            flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
            try:
                fd = os.open(name, flags, 0o600, dir_fd=dir_fd)
            except OSError as exc:  # a link or something else planted under the lock's name
                _unpinned(_core_lock_dir(), f"{name} cannot be opened: {exc.strerror}")
                break
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            cores.append(core)
            fds.append(fd)
            if len(cores) == n:
                return cores, fds
    finally:
        os.close(dir_fd)
    for fd in fds:
        os.close(fd)
    return [], []


def gpu_share(env: dict[str, str], fraction: float) -> None:
    """Let ``fraction`` of each visible GPU's memory go to this process, allocated on demand:
    JAX would otherwise preallocate 75% of it, and a second run on the GPU would fail."""
    env.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    env.setdefault("XLA_PYTHON_CLIENT_MEM_FRACTION", f"{fraction:.3f}")


def _cosil_root() -> str:
    return str(Path(__file__).resolve().parents[2])  # holds cosil/


def unreachable_robot_modules(names: list[str]) -> list[tuple[str, str]]:
    """The robot modules given by name that a job's process cannot import, each with where this
    process found it: through its first path entry only (the working folder, for ``python -m
    cosil``), which a job's ``python -P`` leaves out. A job's path is this one's without that
    entry, with the launcher's cosil root first."""
    job_path = [_cosil_root(), *(sys.path if sys.flags.safe_path else sys.path[1:])]
    unreachable = []
    for name in names:
        top = name.partition(".")[0]
        if top in sys.builtin_module_names:
            continue
        if importlib.machinery.PathFinder.find_spec(top, job_path) is None:
            module = sys.modules.get(top)
            unreachable.append((name, str(getattr(module, "__file__", None) or sys.path[0])))
    return unreachable


def child_env(job: Job, cores: list[int], workers: int | None = None) -> dict[str, str]:
    """The environment of a job's process: thread limits, pinning, platform.

    ``workers``: the local engine's worker count K. Its K runs share this machine's GPU(s),
    if JAX finds one, each with a bit under 1/K of the memory (headroom for CUDA's own use);
    ``CUDA_VISIBLE_DEVICES`` is left as it is. Without it (a Ray task), the job's declared
    ``gpus`` decide: 0 hides the GPUs, a fraction is that share of one. Variables the user
    set win."""
    env = dict(os.environ)
    threads = str(job.cpus)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = threads
    env["PYTHONUNBUFFERED"] = "1"
    env["COSIL_SWEEP_PARENT"] = str(os.getpid())
    env["COSIL_SWEEP_ROOT"] = _cosil_root()
    if cores:
        env["COSIL_SWEEP_CPUS"] = ",".join(map(str, cores))
    if workers is not None:
        gpu_share(env, 0.9 / max(1, workers))
    elif job.gpus == 0:
        # A CPU job must not grab a GPU that happens to be visible (JAX would take 75% of it).
        env.setdefault("JAX_PLATFORMS", "cpu")
    elif job.gpus < 1:
        gpu_share(env, 0.9 * job.gpus)  # GPU shared between runs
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


def _open_log(path: Path) -> Any:
    """The job's log file, opened for appending; a link planted under its name (or under
    ``.sweep`` or ``.sweep/logs``) is refused, never written through."""
    check_dir(path.parent.parent, create=True)
    check_dir(path.parent, create=True)
    return os.fdopen(open_nofollow(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT), "ab")


def spawn(job: Job, workers: int | None = None) -> Running:
    """Launch the job's process (see the module docstring); returns at once. ``workers``: see
    :func:`child_env`."""
    log = _open_log(Path(job.log_path))
    cores, fds = acquire_cores(job.cpus)
    try:
        head = f"# {time.strftime('%Y-%m-%d %H:%M:%S')} {job.kind} {job.name} attempt {job.attempt}"
        head += f" on {socket.gethostname()} cores {cores or 'unpinned'}\n"
        log.write(head.encode())
        log.flush()
        proc = subprocess.Popen(
            [sys.executable, "-P", "-c", _BOOT, json.dumps(job.to_dict())],
            env=child_env(job, cores, workers),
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
