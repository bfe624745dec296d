"""What runs with the same robot, seed and settings share, computed once and cached."""

from __future__ import annotations

from collections.abc import Callable

import cosil
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.expert import expert_cache_path, expert_demonstrations
from cosil.coadapt.learner import Learner


def make_env(config: CoDesignConfig) -> cosil.envs.CoDesignEnv:
    return cosil.envs.make(config.robot, markers=tuple(config.markers)).unwrapped


def learner_for(config: CoDesignConfig) -> Learner:
    env = make_env(config)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    return Learner(config, obs_dim, act_dim, env.default_design.size)


def prepare_shared(config: CoDesignConfig, log: Callable[[str], None] = print) -> list[str]:
    """Compute (or find in ``config.cache_dir``) the parts of a run that other runs with the
    same robot, seed and settings reuse: the expert demonstrations. Returns the cache paths."""
    if not config.uses_imitation:
        return []
    expert_demonstrations(config, learner_for(config), lambda: make_env(config), log)
    return [str(expert_cache_path(config))]
