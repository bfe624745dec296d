"""The initial demonstrations D^E (Sec. 4.1): an expert trained on one random design.

The expert is plain SAC (env reward only) trained for ``expert_episodes`` on a uniformly random
design; its deterministic policy then records ``demos`` episodes of marker features. Runs with
the same robot, seed and settings share one expert through the cache of :mod:`cosil.runs.cache`.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import numpy as np

import cosil
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.learner import Learner
from cosil.coadapt.online import OnlineAgent, policy_episode, train_episode, transition_buffer
from cosil.imitation import Demonstrations


def train_expert(
    config: CoDesignConfig,
    learner: Learner,
    env: cosil.envs.CoDesignEnv,
    log: Callable[[str], None] = print,
) -> tuple[Demonstrations, dict]:
    """D^E and a description of the expert (its design and returns)."""
    steps, episodes = config.schedule.max_episode_steps, config.imitation.expert_episodes
    rng = np.random.default_rng([config.seed, 0xE4])  # the expert's own stream
    design = rng.uniform(env.design_space.low, env.design_space.high)
    env.reset(seed=config.seed + 10_007, options={"design": design})
    key = jax.random.PRNGKey(config.seed + 10_007)
    key, init_key = jax.random.split(key)
    online = OnlineAgent(agent=learner.init_expert(init_key), sail=None)
    capacity = min(episodes * steps, config.schedule.buffer_capacity)
    dims = env.observation_space.shape[0], env.action_space.shape[0], env.feature_dim
    buffer = transition_buffer(max(capacity, config.sac.batch_size), *dims, steps)
    returns = []
    for episode in range(episodes):
        key, episode_key = jax.random.split(key)
        ep = train_episode(
            env, learner, online, buffer, None, None, rng, episode_key, imitate=False
        )
        returns.append(ep.env_return)
        log(f"expert episode {episode + 1}/{episodes}: return {ep.env_return:.1f}")
    recorded = [
        policy_episode(env, learner, online.agent, steps) for _ in range(config.imitation.demos)
    ]
    demos = Demonstrations([e.features for e in recorded], [e.env_return for e in recorded])
    info = {
        "design": design.tolist(),
        "training_returns": returns,
        "demo_returns": [e.env_return for e in recorded],
    }
    return demos, info
