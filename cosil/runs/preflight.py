"""What a run checks before it starts: buffers that fit this machine's memory and a cache
directory that is a writable directory, refused before any run directory or work."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.learner import make_env
from cosil.coadapt.online import buffer_bytes
from cosil.runs.atomic import describe_os_error
from cosil.runs.cache import cache_dir
from cosil.runs.files import check_names

__all__ = ["check_cache_flag", "check_memory", "ensure_cache", "make_cache_flag", "preflight"]


def check_memory(config: CoDesignConfig) -> None:
    """Refuse buffers larger than this machine's memory (before any directory or work)."""
    env = make_env(config)
    dims = env.observation_space.shape[0], env.action_space.shape[0], env.feature_dim
    need = buffer_bytes(config, *dims)
    have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if need > have:
        raise ValueError(
            f"buffer_capacity = {config.schedule.buffer_capacity} is not allowed here: the "
            f"transition buffers would take {need / 2**30:.1f} GiB and this machine has "
            f"{have / 2**30:.1f} GiB; choose at most about "
            f"{int(config.schedule.buffer_capacity * have / need * 0.8)}"
        )


def ensure_cache(config: CoDesignConfig, origin: Path | None = None) -> Path:
    """The cache directory of ``config``, created if missing, refused unless writable.

    ``origin``: the file the path came from (a run's ``config.json``) rather than this command
    line: a path from another machine, so only a missing last part is created (never a tree of
    parents), and an error names that file and the way out (``--cache-dir``)."""
    cache = cache_dir(config)
    field = "cache_dir" if origin is None else f"{origin}: cache_dir"
    fix = "choose a writable directory" if origin is None else "pass --cache-dir DIR"
    if cache.exists() and not cache.is_dir():
        raise ValueError(f"{field} = {str(cache)!r} is not allowed: it is not a directory; {fix}")
    if origin is not None and not cache.exists() and not cache.parent.is_dir():
        raise ValueError(f"{field} = {str(cache)!r} does not exist on this machine; {fix}")
    try:
        _make_writable(cache, parents=origin is None)
    except OSError as exc:
        raise ValueError(
            f"{field} = {str(cache)!r} is not allowed: {describe_os_error(exc)}; {fix}"
        ) from None
    return cache


def preflight(config: CoDesignConfig, cache_origin: Path | None = None) -> None:
    """Refuse, before the run directory or any work, what cannot succeed: buffers larger than
    this machine's memory, a cache directory that is not a writable directory (created now:
    see :func:`ensure_cache`)."""
    check_memory(config)
    ensure_cache(config, cache_origin)


def check_cache_flag(path: Path) -> None:
    check_names(path, "--cache-dir")
    if path.exists() and not path.is_dir():
        raise ValueError(f"--cache-dir {path} is not allowed: it is not a directory")


def make_cache_flag(path: Path) -> None:
    """Asked for on the command line: created (with parents) and tried now, needed or not."""
    try:
        _make_writable(path, parents=True)
    except OSError as exc:
        raise ValueError(f"--cache-dir {path} is not allowed: {describe_os_error(exc)}") from None


def _make_writable(path: Path, parents: bool) -> None:
    """``path`` created if missing and a file made and removed in it (raises ``OSError``)."""
    path.mkdir(parents=parents, exist_ok=True)
    tempfile.TemporaryFile(dir=path).close()
