"""An agent learning online on one design: act, store each transition, update as it goes."""

from __future__ import annotations

from dataclasses import dataclass

import jax
import numpy as np

from cosil.agents import ReplayBuffer, SACState
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.learner import Learner
from cosil.coadapt.rollout import Episode, run_episode
from cosil.envs.base import CoDesignEnv
from cosil.imitation import Demonstrations, SailState

TRANSITION_FIELDS = ("obs", "action", "reward", "next_obs", "done", "feat", "next_feat")


def transition_buffer(capacity: int, obs_dim: int, act_dim: int, feat_dim: int) -> ReplayBuffer:
    """A replay buffer of transitions with their marker features."""
    shapes = {
        "obs": (obs_dim,),
        "action": (act_dim,),
        "reward": (),
        "next_obs": (obs_dim,),
        "done": (),
        "feat": (feat_dim,),
        "next_feat": (feat_dim,),
    }
    return ReplayBuffer(capacity, shapes)


@dataclass
class OnlineAgent:
    """The individual agent (and SAIL critic) while it trains on the current design.

    Attributes:
        agent: its SAC state.
        sail: the SAIL critic (None without imitation).
        since_update: env steps since the last update call.
        updates: updates made on the current design.
        steps: env steps taken overall (random actions while below ``random_steps``).
    """

    agent: SACState
    sail: SailState | None
    since_update: int = 0
    updates: int = 0
    steps: int = 0


def train_episode(
    env: CoDesignEnv,
    learner: Learner,
    online: OnlineAgent,
    C: ReplayBuffer,
    P: ReplayBuffer,
    demos: Demonstrations | None,
    rng: np.random.Generator,
    key: jax.Array,
    *,
    imitate: bool,
) -> Episode:
    """One training episode (Algorithm 1, lines 5-11): every ``update_every`` steps the
    agent makes ``update_every x updates_per_step`` updates on batches from C, once C holds a
    batch. Random actions for the run's first ``random_steps`` steps."""
    schedule, batch_size = learner.config.schedule, learner.sac.batch_size
    k = schedule.update_every * schedule.updates_per_step
    keys = np.asarray(jax.random.split(key, schedule.max_episode_steps))
    act_dim = learner.act_dim

    def choose(obs: np.ndarray, t: int) -> np.ndarray:
        if online.steps < schedule.random_steps:
            return rng.uniform(-1.0, 1.0, act_dim)
        return learner.act(online.agent, obs, keys[t])

    def on_transition(obs, action, reward, next_obs, terminated, feat, next_feat) -> None:
        C.add(
            obs=obs,
            action=action,
            reward=reward,
            next_obs=next_obs,
            done=float(terminated),
            feat=feat,
            next_feat=next_feat,
        )
        online.steps += 1
        online.since_update += 1
        if online.since_update >= schedule.update_every:
            online.since_update = 0
            if len(C) >= batch_size:
                online.agent, online.sail, _ = learner.individual_updates(
                    online.agent, online.sail, demos, rng, k, C, P, imitate
                )
                online.updates += k

    return run_episode(env, choose, schedule.max_episode_steps, on_transition)


def policy_episode(env: CoDesignEnv, learner: Learner, agent: SACState, max_steps: int) -> Episode:
    """An episode of the deterministic policy (no learning): recording demonstrations."""
    key = np.zeros(2, np.uint32)
    return run_episode(env, lambda obs, _t: learner.act(agent, obs, key, True), max_steps)


def buffer_bytes(config: CoDesignConfig, obs_dim: int, act_dim: int, feat_dim: int) -> int:
    """Memory the run's transition buffers take (P, C and the expert's), float32 columns."""
    row = 4 * (2 * obs_dim + act_dim + 2 + 2 * feat_dim)
    s = config.schedule
    per_design = max(s.episodes_per_design * s.max_episode_steps, config.sac.batch_size)
    expert = min(config.imitation.expert_episodes * s.max_episode_steps, s.buffer_capacity)
    return row * (s.buffer_capacity + per_design + (expert if config.uses_imitation else 0))
