"""The child side of a job: what :func:`cosil.sweep.spawn.spawn`'s process runs, then records
in the job's result file."""

from __future__ import annotations

import errno
import json
import time
from pathlib import Path
from typing import Any

from cosil.runs.atomic import RunDirError
from cosil.sweep.jobs import REFUSED, Job
from cosil.sweep.rundirs import clear_unstarted, run_dir_state

__all__ = ["worker_main"]

#: Failures that another attempt may not meet (the command line refuses the rest, exit 2).
_TRANSIENT = (errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EAGAIN)


def _run(payload: dict[str, Any]) -> str:
    from cosil.coadapt.config import CoDesignConfig
    from cosil.runs.lifecycle import resume, train

    path = Path(payload["run_dir"])
    state = run_dir_state(path)
    if state == "completed":
        return "already completed"
    if state == "foreign":
        raise RuntimeError(f"{path} holds files but no config.json; it is not a cosil run")
    if state == "new":
        if path.exists():
            clear_unstarted(path)
        train(CoDesignConfig.from_dict(payload["config"]), path, interactive=False)
        return "trained"
    # As plain `cosil resume`: killed before its first checkpoint, the run starts over (resume
    # logs the rows it drops); rows no checkpoint covers, or none usable, are a refusal.
    # The sweep's own cache, not the one config.json names: a copied sweep uses its copy's.
    resume(path, interactive=False, cache_dir=payload["config"].get("cache_dir"))
    return "resumed"


def _prepare(payload: dict[str, Any]) -> list[str]:
    from cosil.coadapt.config import CoDesignConfig
    from cosil.runs.lifecycle import prepare_shared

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
    from cosil.envs import import_robot_modules
    from cosil.runs.files import write_in_dir
    from cosil.runs.lifecycle import StoppedBySignal
    from cosil.runs.signals import signal_exit_code

    job = Job.from_dict(json.loads(argv[0]))
    import_robot_modules()  # the sweep's robot modules ($COSIL_ROBOT_MODULES)
    start = time.time()
    result: dict[str, Any] = {"kind": job.kind, "name": job.name, "attempt": job.attempt}
    try:
        if job.kind == "run":
            result["action"] = _run(job.payload)
        elif job.kind == "prepare":
            result["paths"] = _prepare(job.payload)
        else:
            raise ValueError(f"job kind = {job.kind!r}; allowed: run, prepare")
    except StoppedBySignal as exc:  # checkpointed: the next sweep continues it
        print(f"# {exc}", flush=True)
        return signal_exit_code(exc.signal_name)
    except (ValueError, RunDirError) as exc:
        if isinstance(exc, RunDirError) and exc.errno in _TRANSIENT:
            raise  # a full disk may have room again: the scheduler retries
        print(f"cosil: error: {exc}", flush=True)  # a refusal: one line, as `cosil` gives it
        return REFUSED
    result["wall_time"] = time.time() - start
    # never through a link in place of .sweep/results
    write_in_dir(job.result_path, (json.dumps(result, allow_nan=False) + "\n").encode())
    print(f"# done: {json.dumps(result)}", flush=True)
    return 0
