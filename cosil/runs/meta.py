"""A run's provenance (``meta.json``): the code's version and commit, the libraries, the host."""

from __future__ import annotations

import datetime as _dt
import importlib.metadata
import os
import platform
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import cosil


def now() -> str:
    """The UTC time, to the second."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _git_info() -> dict[str, Any]:
    """Commit of the checkout the package was imported from, best effort (None if unknown)."""
    src = Path(__file__).resolve().parent
    try:

        def git(*args: str) -> str:
            return subprocess.run(
                ["git", "-C", str(src), *args],
                capture_output=True,
                text=True,
                timeout=5,
                check=True,
            ).stdout.strip()

        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
        return {"commit": commit, "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def collect_meta() -> dict[str, Any]:
    """Provenance of this process: versions, commit, host, time."""
    return {
        "cosil_version": cosil.__version__,  # the code running (editable metadata can lag)
        "git": _git_info(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "versions": {
            d: _version(d)
            for d in ("numpy", "jax", "jaxlib", "flax", "optax", "mujoco", "gymnasium")
        },
        "hostname": socket.gethostname(),
        "pid": os.getpid(),
        "argv": list(sys.argv),
        "start_time": now(),
    }
