"""What a run checks before it starts: buffers that fit this machine's memory and a cache
directory that is a writable directory, refused before any run directory or work."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.learner import make_env
from cosil.coadapt.online import buffer_bytes
from cosil.runs.atomic import describe_os_error
from cosil.runs.cache import cache_dir
from cosil.runs.files import JSON_LIMIT, TABLE_LIMIT, check_names

__all__ = ["check_cache_flag", "check_memory", "ensure_cache", "make_cache_flag", "preflight"]

_ROW_BYTES = 128  # more than a metrics.csv row takes
_NETWORK_COPIES = 16  # fewer than the run holds: two agents' policies, critics, targets, Adam


def check_memory(config: CoDesignConfig) -> None:
    """Refuse, before any directory or work, sizes this machine or the run's own files cannot
    hold: transition buffers, per-episode arrays and networks beyond its memory, tables and a
    config.json beyond what cosil reads back (the run's resume, report and video would refuse
    them)."""
    env = make_env(config)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    need = buffer_bytes(config, obs_dim, act_dim, env.feature_dim)
    if need > have:
        raise ValueError(
            f"buffer_capacity = {config.schedule.buffer_capacity} is not allowed here: the "
            f"transition buffers would take {need / 2**30:.1f} GiB and this machine has "
            f"{have / 2**30:.1f} GiB; choose at most about "
            f"{int(config.schedule.buffer_capacity * have / need * 0.8)}"
        )
    _check_episodes(config, obs_dim, have)
    _check_networks(config, obs_dim, act_dim, have)
    size = len(json.dumps(config.to_dict(), indent=2, ensure_ascii=False).encode())
    if size > JSON_LIMIT:
        raise ValueError(
            f"the config would make a config.json of {size / 2**20:.1f} MiB, more than the "
            f"{JSON_LIMIT >> 20} MiB cosil reads back (its resume, report and video would refuse "
            "it); a design_sequence of that size is no run's: give fewer designs"
        )


def _check_episodes(config: CoDesignConfig, obs_dim: int, have: int) -> None:
    """Every episode keeps its start state in memory (R0) and a row in metrics.csv."""
    s = config.schedule
    episodes = (s.bootstrap_designs + s.designs) * s.episodes_per_design
    most = min(have // (8 * obs_dim), TABLE_LIMIT // _ROW_BYTES)
    if episodes > most:
        raise ValueError(
            f"designs = {s.designs} is not allowed here: {s.bootstrap_designs} + {s.designs} "
            f"designs of {s.episodes_per_design} episodes are {episodes} episodes, and this "
            f"machine's memory and cosil's tables hold at most {most}; choose at most "
            f"{max(0, most // max(s.episodes_per_design, 1) - s.bootstrap_designs)} designs"
        )


def _check_networks(config: CoDesignConfig, obs_dim: int, act_dim: int, have: int) -> None:
    """The networks' parameters, each held many times over (agents, targets, optimiser
    moments): a lower bound of what they take."""
    widths = list(config.sac.hidden_sizes)
    params = sum(
        (a + 1) * b for a, b in zip([obs_dim + act_dim, *widths], [*widths, 1], strict=True)
    )
    need = 4 * params * _NETWORK_COPIES
    if need > have:
        raise ValueError(
            f"hidden_sizes = {widths} is not allowed here: the networks would take at least "
            f"{need / 2**30:.1f} GiB and this machine has {have / 2**30:.1f} GiB"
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
    if origin is not None and cache.is_dir():
        why = _not_own_cache(cache)
        if why:
            raise ValueError(f"{field} = {str(cache)!r} is not allowed: {why}; {fix}")
    try:
        _make_writable(cache, parents=origin is None)
    except OSError as exc:
        raise ValueError(
            f"{field} = {str(cache)!r} is not allowed: {describe_os_error(exc)}; {fix}"
        ) from None
    return cache


#: what a cosil cache directory holds (lock and temporary files are hidden)
_CACHE_ENTRIES = frozenset({"experts", "bootstrap"})


def _not_own_cache(cache: Path) -> str | None:
    """Why a cache directory named by a run's ``config.json`` (a folder from elsewhere chooses
    it) is not one to write experts and bootstrap runs into, or ``None``: it must hold what a
    cosil cache holds and nothing else (a lab's shared cache is fine), and an empty one must be
    this user's."""
    entries = sorted(p.name for p in cache.iterdir() if not p.name.startswith("."))
    others = [name for name in entries if name not in _CACHE_ENTRIES]
    if others:
        shown = ", ".join(others[:3]) + (", ..." if len(others) > 3 else "")
        return f"it holds {shown}; allowed: a cosil cache (experts/, bootstrap/) or a new folder"
    owner = cache.stat().st_uid
    if not entries and owner != os.getuid():
        return (
            f"it is an empty folder of user id {owner}, not yours; allowed: a cosil cache "
            "(experts/, bootstrap/) or a folder of yours"
        )
    return None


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
