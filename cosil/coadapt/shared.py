"""What runs with the same robot, seed and settings share, computed once and cached.

* The expert demonstrations D^E (see :mod:`cosil.coadapt.expert`).
* The bootstrap designs (Sec. 4.1): plain SAC on ``bootstrap_designs`` random designs, which
  seeds P. They are the same for every method, so they run once as a plain-SAC run of their own
  (``designs = 0``) in ``<cache>/bootstrap/<key>/``, with checkpoints like any run, and every
  run with the same key continues from its final state. A run that adopts it is bit for bit the
  run that computed its bootstrap itself (tested).
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import hashlib
import json
from collections.abc import Callable, Iterator
from pathlib import Path

import cosil
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.expert import cache_dir, expert_cache_path, expert_demonstrations
from cosil.coadapt.learner import Learner

#: Config fields the bootstrap designs depend on (its cache key).
BOOTSTRAP_FIELDS = (
    "robot", "seed", "bootstrap_designs", "episodes_per_design", "max_episode_steps",
    "random_steps", "updates_per_step", "update_every", "pop_updates", "individual_p_fraction",
    "markers", "hidden", "lr", "gamma", "tau", "alpha", "auto_entropy", "q_weight_decay",
    "grad_clip", "batch_size", "buffer_capacity", "normalisation", "rl_reward_scale",
    "reward_norm_scale", "reward_norm_shift", "score_top_fraction",
)  # fmt: skip


def make_env(config: CoDesignConfig) -> cosil.envs.CoDesignEnv:
    return cosil.envs.make(config.robot, markers=tuple(config.markers)).unwrapped


def learner_for(config: CoDesignConfig) -> Learner:
    env = make_env(config)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    return Learner(config, obs_dim, act_dim, env.default_design.size)


def bootstrap_config(config: CoDesignConfig) -> CoDesignConfig:
    """The plain-SAC run of ``config``'s bootstrap designs alone."""
    return dataclasses.replace(
        config,
        method="coadapt",
        omega=0.0,
        omega_opt=0.0,
        update_demos=False,
        designs=0,
        share_bootstrap=False,
    )


def bootstrap_dir(config: CoDesignConfig) -> Path:
    fields = {name: getattr(config, name) for name in BOOTSTRAP_FIELDS}
    fields["version"] = cosil.__version__
    digest = hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]
    return cache_dir(config) / "bootstrap" / f"{config.robot}-seed{config.seed}-{digest}"


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive lock, so concurrent runs compute a shared part once."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_suffix(".lock"), "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield


def prepare_bootstrap(config: CoDesignConfig) -> Path | None:
    """The finished shared bootstrap run of ``config`` (computed or continued if needed)."""
    if config.bootstrap_designs == 0 or not config.share_bootstrap:
        return None
    from cosil.experiment.rundir import RunDir
    from cosil.experiment.session import resume, train

    path = bootstrap_dir(config)
    with _locked(path):
        if not path.exists():
            train(bootstrap_config(config), path, interactive=False)
        elif RunDir.open(path).status != "completed":
            resume(path, interactive=False)
    return path


def prepare_shared(config: CoDesignConfig, log: Callable[[str], None] = print) -> list[str]:
    """Compute (or find in the cache) the expert demonstrations and the bootstrap designs of
    ``config``, which other runs with the same robot, seed and settings reuse. Returns the
    cache paths."""
    paths = []
    if config.uses_imitation:
        path = expert_cache_path(config)
        with _locked(path):
            expert_demonstrations(config, learner_for(config), lambda: make_env(config), log)
        paths.append(str(path))
    boot = prepare_bootstrap(config)
    if boot is not None:
        paths.append(str(boot))
    return paths
