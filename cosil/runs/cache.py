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
:mod:`cosil.coadapt.config`).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import io
import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

import cosil
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.expert import train_expert
from cosil.coadapt.fields import leaves
from cosil.coadapt.learner import learner_for, make_env
from cosil.imitation import Demonstrations
from cosil.runs.atomic import atomic_write_bytes


def key_fields(kind: str) -> tuple[str, ...]:
    """The flat names of the config fields that declare (metadata ``kind``: ``"expert"`` or
    ``"bootstrap"``) that the cached part depends on; raises if a field declares nothing."""
    names = []
    for leaf in leaves(CoDesignConfig):
        depends = getattr(leaf, kind)
        if depends is None:
            raise TypeError(f"config field {leaf.name} does not declare whether {kind} uses it")
        if depends:
            names.append(leaf.name)
    return tuple(names)


def cache_dir(config: CoDesignConfig) -> Path:
    if config.bookkeeping.cache_dir:
        return Path(config.bookkeeping.cache_dir)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cosil"


def _key(config: CoDesignConfig, kind: str) -> str:
    flat = config.to_dict()
    values = {name: flat[name] for name in key_fields(kind)}
    values["version"] = cosil.__version__
    digest = hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:16]
    return f"{config.robot}-seed{config.seed}-{digest}"


def expert_cache_path(config: CoDesignConfig) -> Path:
    """Where the expert demonstrations of ``config`` are (or will be) cached."""
    return cache_dir(config) / "experts" / f"{_key(config, 'expert')}.npz"


def bootstrap_dir(config: CoDesignConfig) -> Path:
    """The run directory of ``config``'s shared bootstrap designs."""
    return cache_dir(config) / "bootstrap" / _key(config, "bootstrap")


def cached_expert(
    config: CoDesignConfig, log: Callable[[str], None] = print
) -> tuple[Demonstrations, dict]:
    """D^E of ``config`` from the cache, else trained and cached; with the expert's description
    (its design, returns, cache path and whether it came from the cache)."""
    path = expert_cache_path(config)
    if path.exists():
        with np.load(path) as f:
            demos = _unpack(f)
            info = json.loads(str(f["info"]))
        log(f"expert demonstrations from the cache {path}")
        return demos, info | {"cache": str(path), "cached": True}
    demos, info = train_expert(config, learner_for(config), make_env(config), log)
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
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, buf.getvalue())


def _unpack(f: np.lib.npyio.NpzFile) -> Demonstrations:
    bounds = np.cumsum(f["lengths"])[:-1]
    return Demonstrations(np.split(f["features"], bounds), f["returns"].tolist())


@contextlib.contextmanager
def locked(path: Path) -> Iterator[None]:
    """An exclusive lock, so concurrent runs compute a shared part once."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_suffix(".lock"), "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield
