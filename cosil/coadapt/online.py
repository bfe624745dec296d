"""An agent learning online on one design: act, store each transition, update as it goes."""

from __future__ import annotations

from dataclasses import dataclass

import jax
import numpy as np

from cosil.agents import SACState
from cosil.agents.device_replay import DeviceReplay, pack_row
from cosil.coadapt import diagnostics
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.learner import Learner, individual_step
from cosil.coadapt.rollout import Episode, run_episode
from cosil.envs.base import CoDesignEnv
from cosil.imitation import Demonstrations, SailState

TRANSITION_FIELDS = ("obs", "action", "reward", "next_obs", "done", "feat", "next_feat")


def transition_buffer(
    capacity: int, obs_dim: int, act_dim: int, feat_dim: int, stage_rows: int = 0
) -> DeviceReplay:
    """A replay buffer of transitions with their marker features, on the device;
    ``stage_rows``: an episode's worth, for a buffer the training step writes (C)."""
    return DeviceReplay(capacity, transition_shapes(obs_dim, act_dim, feat_dim), stage_rows)


def transition_shapes(obs_dim: int, act_dim: int, feat_dim: int) -> dict[str, tuple[int, ...]]:
    sizes = (obs_dim, act_dim, 0, obs_dim, 0, feat_dim, feat_dim)
    return {f: ((n,) if n else ()) for f, n in zip(TRANSITION_FIELDS, sizes, strict=True)}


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
    C: DeviceReplay,
    P: DeviceReplay | None,
    demos: Demonstrations | None,
    rng: np.random.Generator,
    key: jax.Array,
    *,
    imitate: bool,
) -> Episode:
    """One training episode (Algorithm 1, lines 5-11): each env step is one compiled call
    that stores the transition in C, makes ``update_every x updates_per_step`` updates every
    ``update_every`` steps once C holds a batch (batches sampled on the device), and returns
    the next action. Random actions for the run's first ``random_steps`` steps. ``P``: the
    all-designs buffer, sampled when ``individual_p_fraction`` > 0 (None: C only). The
    episode's ``diagnostics`` are the means of its update metrics (one device read)."""
    schedule, settings = learner.config.schedule, learner.step_settings
    if C.stage is None or C.stage.capacity < schedule.max_episode_steps:
        raise ValueError("train_episode needs C with an episode's worth of staging rows")
    keys = np.asarray(jax.random.split(key, schedule.max_episode_steps + 1))  # on the host
    mix = P if (P is not None and P is not C and len(P) > 0 and len(settings.counts) > 1) else None
    device_demos = learner.demos_on_device(demos) if imitate else None
    pending: list[np.ndarray | None] = [None]
    steps = [0]

    def choose(obs: np.ndarray, t: int) -> np.ndarray:
        if online.steps < schedule.random_steps:
            return rng.uniform(-1.0, 1.0, learner.act_dim)
        if pending[0] is None:  # the episode's first action
            return learner.act(online.agent, obs, keys[schedule.max_episode_steps])
        return pending[0]

    def on_transition(obs, action, reward, next_obs, terminated, feat, next_feat) -> None:
        row = pack_transition(obs, action, reward, next_obs, terminated, feat, next_feat)
        online.steps += 1
        online.since_update += 1
        steps[0] += 1
        update = False
        if online.since_update >= schedule.update_every:
            online.since_update = 0
            update = len(C) + 1 >= learner.sac.batch_size
        last = terminated or steps[0] == schedule.max_episode_steps
        act_next = not last and online.steps >= schedule.random_steps
        # SAIL and D go in only where they are used: every other step (expert, bootstrap,
        # no update) is then one compiled variant for every run of these shapes.
        uses_il = imitate and update
        online.agent, sail, C.stage, action, diag[0] = individual_step(
            online.agent, online.sail if uses_il else None, C.buf, C.stage,
            mix.buf if mix else None, device_demos if uses_il else None,
            row, keys[steps[0] - 1], diag[0], settings, update, uses_il,
        )  # fmt: skip
        if uses_il:
            online.sail = sail
        C.staged_one()
        if update:
            online.updates += settings.k
            updates[0] += settings.k
        pending[0] = np.asarray(action, np.float64) if act_next else None

    diag, updates = [diagnostics.zeros()], [0]
    episode = run_episode(env, choose, schedule.max_episode_steps, on_transition)
    C.flush()  # the episode's rows join C's main ring: one call an episode
    episode.diagnostics = {"online_updates": float(updates[0])} | diagnostics.episode_means(diag[0])
    return episode


def pack_transition(obs, action, reward, next_obs, terminated, feat, next_feat) -> np.ndarray:
    """One transition as one float32 vector (one copy to the device with the step call)."""
    values = (obs, action, reward, next_obs, float(terminated), feat, next_feat)
    return pack_row(dict(zip(TRANSITION_FIELDS, values, strict=True)))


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
