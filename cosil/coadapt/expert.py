"""The initial demonstrations D^E (Sec. 4.1): an expert trained on one random design.

The expert is plain SAC (env reward only) trained for ``expert_episodes`` on a uniformly random
design; its deterministic policy then records ``demos`` episodes of marker features. The result
is cached on disk under a key of everything it depends on, so every method and run with the same
robot, seed and settings shares one expert.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np

import cosil
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.learner import Learner
from cosil.coadapt.online import OnlineAgent, policy_episode, train_episode, transition_buffer
from cosil.experiment.atomic import atomic_write_bytes
from cosil.imitation import Demonstrations

#: Config fields the expert depends on (its cache key).
EXPERT_FIELDS = (
    "robot", "seed", "markers", "max_episode_steps", "expert_episodes", "demos", "random_steps",
    "update_every", "updates_per_step", "hidden", "lr", "gamma", "tau", "alpha", "auto_entropy",
    "q_weight_decay", "grad_clip", "batch_size", "normalisation", "rl_reward_scale",
    "reward_norm_scale", "reward_norm_shift",
)  # fmt: skip


def cache_dir(config: CoDesignConfig) -> Path:
    if config.cache_dir:
        return Path(config.cache_dir)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cosil"


def expert_cache_path(config: CoDesignConfig) -> Path:
    """Where the expert demonstrations of ``config`` are (or will be) cached."""
    fields = {name: getattr(config, name) for name in EXPERT_FIELDS}
    fields["version"] = cosil.__version__
    digest = hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]
    return cache_dir(config) / "experts" / f"{config.robot}-seed{config.seed}-{digest}.npz"


def expert_demonstrations(
    config: CoDesignConfig,
    learner: Learner,
    make_env: Callable[[], cosil.envs.CoDesignEnv],
    log: Callable[[str], None] = print,
) -> tuple[Demonstrations, dict]:
    """D^E and a description of the expert (its design, returns, cache path)."""
    path = expert_cache_path(config)
    if path.exists():
        with np.load(path) as f:
            demos = _unpack(f)
            info = json.loads(str(f["info"]))
        log(f"expert demonstrations from the cache {path}")
        return demos, info | {"cache": str(path), "cached": True}

    env = make_env()
    rng = np.random.default_rng([config.seed, 0xE4])  # the expert's own stream
    design = rng.uniform(env.design_space.low, env.design_space.high)
    env.reset(seed=config.seed + 10_007, options={"design": design})
    key = jax.random.PRNGKey(config.seed + 10_007)
    key, init_key = jax.random.split(key)
    online = OnlineAgent(agent=learner.init_expert(init_key), sail=None)
    capacity = min(config.expert_episodes * config.max_episode_steps, config.buffer_capacity)
    buffer = transition_buffer(max(capacity, config.batch_size), *_dims(env))
    returns = []
    for episode in range(config.expert_episodes):
        key, episode_key = jax.random.split(key)
        ep = train_episode(
            env, learner, online, buffer, buffer, None, rng, episode_key, imitate=False
        )
        returns.append(ep.env_return)
        log(f"expert episode {episode + 1}/{config.expert_episodes}: return {ep.env_return:.1f}")
    recorded = [
        policy_episode(env, learner, online.agent, config.max_episode_steps)
        for _ in range(config.demos)
    ]
    demos = Demonstrations([e.features for e in recorded], [e.env_return for e in recorded])
    info = {
        "design": design.tolist(),
        "training_returns": returns,
        "demo_returns": [e.env_return for e in recorded],
    }
    _save(path, demos, info)
    log(f"expert demonstrations (mean return {np.mean(info['demo_returns']):.1f}) cached in {path}")
    return demos, info | {"cache": str(path), "cached": False}


def _dims(env: cosil.envs.CoDesignEnv) -> tuple[int, int, int]:
    return env.observation_space.shape[0], env.action_space.shape[0], env.feature_dim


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
