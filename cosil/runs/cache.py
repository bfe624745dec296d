"""What runs with the same robot, seed and settings share, computed once and cached on disk.

* The expert demonstrations D^E (:func:`cosil.coadapt.expert.train_expert`), one ``.npz`` under
  ``<cache>/experts/``.
* The bootstrap designs (Sec. 4.1): plain SAC on ``bootstrap_designs`` random designs, which
  seeds P. They are the same for every method, so they run once as a plain-SAC run of their own
  (``designs = 0``) in ``<cache>/bootstrap/<key>/``, with checkpoints like any run, and every
  run with the same key continues from its final state. A run that adopts it is bit for bit the
  run that computed its bootstrap itself (tested).

Each entry's name holds a digest of the code's version and of the config fields it depends on,
as each field declares in its metadata (``expert``, ``bootstrap``; see
:mod:`cosil.coadapt.config`), and for a robot of the user's own (``--robot-module``) a digest of
its code and stock model (:func:`robot_digest`), which cosil's version cannot cover.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import inspect
import io
import json
import os
import time
import warnings
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

import cosil
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.expert import train_expert
from cosil.coadapt.fields import dependent
from cosil.coadapt.learner import learner_for, make_env
from cosil.envs import ROBOTS, make
from cosil.imitation import Demonstrations
from cosil.runs.atomic import open_nofollow
from cosil.runs.files import TABLE_LIMIT, check_dir, npy_header, read_bytes, write_in_dir
from cosil.runs.mjcf import exact_mjcf


def key_fields(kind: str) -> tuple[str, ...]:
    """The flat names of the config fields that declare (metadata ``kind``: ``"expert"`` or
    ``"bootstrap"``) that the cached part depends on; raises if a field declares nothing."""
    return dependent(CoDesignConfig, kind)


def cache_dir(config: CoDesignConfig) -> Path:
    if config.bookkeeping.cache_dir:
        return Path(config.bookkeeping.cache_dir)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cosil"


def _key(config: CoDesignConfig, kind: str) -> str:
    values = key_values(config, kind) | {"version": cosil.__version__}
    if (robot_code := robot_digest(config.robot)) is not None:
        values["robot_code"] = robot_code
    digest = hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:16]
    return f"{config.robot}-seed{config.seed}-{digest}"


#: Modules whose classes a robot inherits that cosil's version (or an installed package's)
#: already accounts for; the rest of a robot's class hierarchy is the user's code.
_NOT_THE_USERS = ("cosil", "gymnasium", "builtins", "typing", "abc")


@functools.cache
def robot_digest(robot: str) -> str | None:
    """A digest of a robot of the user's own (one not in cosil): the source files of its
    classes outside cosil and its stock model as exact MJCF (assets included), so that editing
    its module (reward, model, box; a comment too) makes new cache entries instead of reusing
    ones computed with the old code. None for cosil's robots, which ``cosil.__version__``
    covers."""
    entry = ROBOTS.get(robot)
    if entry is None or entry.entry_point.startswith("cosil."):
        return None
    env = make(robot).unwrapped  # default options: the config covers the rest
    digest = hashlib.sha256()
    for cls in type(env).__mro__:
        if cls.__module__.partition(".")[0] not in _NOT_THE_USERS:
            source = inspect.getsourcefile(cls)
            digest.update(Path(source).read_bytes() if source else cls.__qualname__.encode())
    digest.update(exact_mjcf(env).encode())
    box = env.design_space
    digest.update(json.dumps([env.design_names, box.low.tolist(), box.high.tolist()]).encode())
    env.close()
    return digest.hexdigest()[:16]


def expert_cache_path(config: CoDesignConfig) -> Path:
    """Where the expert demonstrations of ``config`` are (or will be) cached."""
    return cache_dir(config) / "experts" / f"{_key(config, 'expert')}.npz"


def bootstrap_dir(config: CoDesignConfig) -> Path:
    """The run directory of ``config``'s shared bootstrap designs."""
    return cache_dir(config) / "bootstrap" / _key(config, "bootstrap")


def key_values(config: CoDesignConfig, kind: str) -> dict[str, Any]:
    """The values of the fields ``kind`` (``"expert"`` or ``"bootstrap"``) depends on, as JSON
    gives them back (lists, not tuples), so they compare equal to what an entry recorded."""
    flat = config.to_dict()
    return json.loads(json.dumps({name: flat[name] for name in key_fields(kind)}))


class CacheEntryError(ValueError):
    """A cache entry is unreadable, or was made for other settings than its key says."""


def set_aside(path: Path, why: str, log: Callable[[str], None]) -> Path:
    """Move a bad cache entry out of the way (kept for inspection, never used again)."""
    stamp = time.strftime("%Y%m%dT%H%M%S")
    aside = path.with_name(f"{path.name}.bad-{stamp}-{os.getpid()}")
    os.replace(path, aside)
    message = f"cache entry {path} is not usable ({why}); moved to {aside.name} and rebuilt"
    warnings.warn(message, RuntimeWarning, stacklevel=2)
    log(message)
    return aside


def cached_expert(
    config: CoDesignConfig, log: Callable[[str], None] = print
) -> tuple[Demonstrations, dict]:
    """D^E of ``config`` from the cache, else trained and cached; with the expert's description
    (its design, returns, cache path and whether it came from the cache). Concurrent runs with
    the same key train it once (a lock); a bad entry is reported, set aside and rebuilt."""
    path = expert_cache_path(config)
    wanted = key_values(config, "expert")
    env = make_env(config)
    with locked(path):
        if path.exists():
            try:
                demos, info = _load_expert(path, wanted, env.feature_dim)
                log(f"expert demonstrations from the cache {path}")
                return demos, info | {"cache": str(path), "cached": True}
            except CacheEntryError as exc:
                set_aside(path, str(exc), log)
        demos, info = train_expert(config, learner_for(config), env, log)
        info["key"] = wanted
        _save(path, demos, info)
    log(f"expert demonstrations (mean return {np.mean(info['demo_returns']):.1f}) cached in {path}")
    return demos, info | {"cache": str(path), "cached": False}


def _save(path: Path, demos: Demonstrations, info: dict) -> None:
    buf = io.BytesIO()
    np.savez(
        buf,
        features=np.concatenate(demos.episodes),
        lengths=np.array([len(e) for e in demos.episodes]),
        returns=demos.returns,
        info=json.dumps(info),
    )
    write_in_dir(path, buf.getvalue())  # never through a link in place of experts/


def _load_expert(path: Path, wanted: dict[str, Any], width: int) -> tuple[Demonstrations, dict]:
    """The demonstrations in ``path``, checked whole, against the key's field values and
    against the robot's feature width (finite real numbers only)."""
    try:
        # read as bytes first: a FIFO or device planted under the entry's name would block
        # np.load (and ignore SIGTERM) or read forever
        data = read_bytes(path, TABLE_LIMIT)
        _check_inflated_size(data, TABLE_LIMIT)
        with np.load(io.BytesIO(data), allow_pickle=False) as f:
            features, lengths, returns = f["features"], f["lengths"], f["returns"]
            info = json.loads(str(f["info"]))
    except Exception as exc:  # noqa: BLE001 - any unreadable file (zip, npy, JSON) is bad
        raise CacheEntryError(f"unreadable: {type(exc).__name__}: {exc}") from None
    if not isinstance(info, dict) or info.get("key") != wanted:
        raise CacheEntryError("it was made for other settings than its key")
    ok = (
        features.ndim == 2
        and lengths.ndim == 1
        and returns.shape == lengths.shape
        and np.issubdtype(lengths.dtype, np.integer)
        and lengths.size > 0
        and bool(np.all(lengths > 0))
        and int(lengths.sum()) == len(features)
    )
    if not ok:
        raise CacheEntryError("its arrays are inconsistent")
    if features.shape[1] != width or not all(
        np.issubdtype(a.dtype, np.floating) and bool(np.isfinite(a).all())
        for a in (features, returns)
    ):
        raise CacheEntryError(
            f"its features are not {width} finite real numbers per step, nor its returns finite "
            f"(features {features.dtype} {features.shape}, returns {returns.dtype})"
        )
    bounds = np.cumsum(lengths)[:-1]
    return Demonstrations(np.split(features, bounds), returns.tolist()), info


def _check_inflated_size(data: bytes, limit: int) -> None:
    """Refuse an ``.npz`` whose arrays would take more than ``limit`` bytes, from the zip
    directory and each array's own header, before anything is inflated (a small deflated
    file can declare gigabytes)."""
    total = 0
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        for info in archive.infolist():
            with archive.open(info) as f:
                shape, _, dtype = npy_header(f)
            total += max(info.file_size, int(np.prod(shape, dtype=object)) * dtype.itemsize)
            if total > limit:
                raise ValueError(
                    f"its arrays declare {total} bytes or more ({info.filename}: {dtype} "
                    f"{shape}); allowed: at most {limit}"
                )


@contextlib.contextmanager
def locked(path: Path) -> Iterator[None]:
    """An exclusive lock, so concurrent runs compute a shared part once (its directory is
    checked first: a link planted there is refused before any work)."""
    path.parent.parent.mkdir(parents=True, exist_ok=True)
    check_dir(path.parent, create=True)
    fd = open_nofollow(path.with_name(path.name + ".lock"), os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)
