"""An imitation check on a tiny budget that can fail: COIL imitating a competent
demonstrator on the same design must get more expert-like, and its Q_IL must prefer the
expert's transitions.

The demonstrator is a scripted open-loop gait for the halfcheetah (no training needed; the test
checks it runs forward). COIL (omega = 1: the policy follows Q_IL alone) trains online on the
same design for a few dozen short episodes, its SAIL critic pre-trained against the gait's
marker features on two random-action episodes. Measured:

1. the imitation return of each episode under a FIXED copy of the pre-trained critic (the
   online critic moves with the agent, so its own scores are not comparable across episodes),
   from the first episodes to the last, relative to the gap between the gait and random
   actions under the same critic;
2. how often the trained Q_IL ranks a gait (obs, action) pair above a random-action pair
   (obs from the random episodes, uniform actions): a ranking AUC.

Flipping the sign of the imitation reward (the negative control below) fails both.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil.agents.networks import ensemble_apply
from cosil.coadapt.learner import individual_step, learner_for, make_env
from cosil.coadapt.online import TRANSITION_FIELDS, OnlineAgent, train_episode, transition_buffer
from cosil.coadapt.presets import make_config
from cosil.coadapt.rollout import Episode, run_episode
from cosil.envs.base import CoDesignEnv
from cosil.imitation import Demonstrations, SailState

STEPS = 50  # 2.5 s of simulated time per episode
EPISODES = 30
FIRST, LAST = 4, 8  # episodes averaged at the start and at the end
# A sine per joint (bthigh ... ffoot) at 3 Hz: found by a small random search over phases;
# about 1 m/s forward on average (the test checks its demonstrations do move forward).
GAIT_HZ = 3.0
GAIT_PHASE = np.array([0.9, 2.7, 3.4, 2.7, 3.8, 3.1])
# Thresholds from seeds 0-3 over 40 episodes (5 first, 10 last): rise 0.92, 0.68, 1.04, 0.86 and
# AUC 0.79, 0.71, 0.75, 0.69; with the imitation reward negated: rise -0.10 to -0.28, AUC 0.12
# to 0.45. At this length (30 episodes, 4 first, 8 last; 2026-12-24, seeds 0-1): rise 0.80,
# 0.60 and AUC 0.85, 0.74; negated, rise -0.22, -0.31 and AUC 0.37, 0.35. With batches of 32
# (SAIL 16), not 64 (32), about a third cheaper (seeds 0-2): rise 0.78, 0.67, 0.69 and AUC 0.72,
# 0.77, 0.79; negated (seeds 0-1) rise -0.18, -0.34 and AUC 0.40, 0.20. (32-unit networks
# were cheaper still but rose only 0.61, 0.40, 0.32: too close to the threshold.)
MIN_RISE = 0.3
MIN_AUC = 0.6


@dataclass
class Check:
    rise: float  # (last mean - first mean) / (gait mean - random mean), fixed critic
    auc: float  # P(Q_IL(gait pair) > Q_IL(random pair))
    il_returns: list[float]
    gait_distance: float  # mean metres forward per demonstration
    random_distance: float  # the same for the random-action episodes


def gait(t: int, dt: float) -> np.ndarray:
    return np.sin(2 * np.pi * GAIT_HZ * t * dt + GAIT_PHASE)


def record(
    env: CoDesignEnv, choose, n: int
) -> tuple[list[Episode], dict[str, np.ndarray], list[float]]:
    """``n`` episodes, all their transitions as rows (the fields of C) and the distance each
    episode covered forward (metres)."""
    episodes, distances, rows = [], [], {f: [] for f in TRANSITION_FIELDS}
    start = [0.0]

    def hook(*values) -> None:
        for f, v in zip(TRANSITION_FIELDS, values, strict=True):
            rows[f].append(np.asarray(v, np.float32))

    def choose_and_mark(obs: np.ndarray, t: int) -> np.ndarray:
        if t == 0:
            start[0] = float(env.data.qpos[0])  # rootx after the reset
        return choose(obs, t)

    for _ in range(n):
        episodes.append(run_episode(env, choose_and_mark, STEPS, hook))
        distances.append(float(env.data.qpos[0]) - start[0])
    return episodes, {f: np.stack(v) for f, v in rows.items()}, distances


def fixed_il_return(learner, critic: SailState, demos: Demonstrations, feats) -> float:
    # One fixed expert batch for every episode: only the episode changes the score.
    return learner.episode_imitation_return(critic, demos, feats, np.random.default_rng(7))


def q_il(state, rows: dict[str, np.ndarray]) -> jax.Array:
    """Clipped double Q_IL of (obs, action) rows, as the il twins are applied in SAC."""
    q = ensemble_apply([state.critic["il"]], jnp.asarray(rows["obs"]), jnp.asarray(rows["action"]))
    return jnp.min(q, axis=0)


def imitation_check(seed: int) -> Check:
    config = make_config(
        "halfcheetah", "coil", "smoke", seed=seed, max_episode_steps=STEPS, random_steps=0,
        hidden_sizes=(64, 64), sail_hidden_sizes=(64, 64), batch_size=32, sail_batch_size=16,
        sail_pretrain_updates=500, updates_per_step=4, update_every=STEPS, buffer_capacity=5000,
    )  # fmt: skip
    # update_every = STEPS: one update call at each episode's end (fewer variants to compile).
    env, learner = make_env(config), learner_for(config)
    env.reset(seed=seed, options={"design": env.default_design})
    rng = np.random.default_rng(seed)

    gait_eps, expert, gait_distances = record(env, lambda _obs, t: gait(t, env.dt), 4)
    demos = Demonstrations([e.features for e in gait_eps], [e.env_return for e in gait_eps])
    random_eps, random_rows, random_distances = record(
        env, lambda _obs, _t: rng.uniform(-1, 1, 6), 2
    )

    # C starts with the random episodes (the agent's exploration), no updates on them yet.
    dims = env.observation_space.shape[0], env.action_space.shape[0], env.feature_dim
    C = transition_buffer(config.schedule.buffer_capacity, *dims, STEPS)
    C.add_rows({f: jnp.asarray(v) for f, v in random_rows.items()}, len(random_rows["obs"]))
    key = jax.random.PRNGKey(seed)
    k_agent, k_sail, key = jax.random.split(key, 3)
    online = OnlineAgent(learner.init_agent(k_agent), learner.init_sail(k_sail, env.feature_dim))
    online.sail, _ = learner.sail_pretrain(online.sail, demos, rng, C)
    judge = jax.tree_util.tree_map(lambda x: jnp.array(x, copy=True), online.sail)

    def score(episodes) -> float:
        return float(
            np.mean([fixed_il_return(learner, judge, demos, e.features) for e in episodes])
        )

    il_returns = []
    for _ in range(EPISODES):
        key, k_episode = jax.random.split(key)
        ep = train_episode(env, learner, online, C, None, demos, rng, k_episode, imitate=True)
        il_returns.append(fixed_il_return(learner, judge, demos, ep.features))
    gap = score(gait_eps) - score(random_eps)
    rise = (np.mean(il_returns[-LAST:]) - np.mean(il_returns[:FIRST])) / gap

    # The random episodes' own (obs, uniform action) pairs: the agent has trained on them.
    q_gait, q_random = q_il(online.agent, expert), q_il(online.agent, random_rows)
    auc = float(jnp.mean(q_gait[:, None] > q_random[None, :]))
    return Check(
        float(rise),
        auc,
        il_returns,
        float(np.mean(gait_distances)),
        float(np.mean(random_distances)),
    )


@pytest.fixture
def flipped_il_reward(monkeypatch):
    """The imitation reward of the fused update negated (a broken pipeline)."""
    module = sys.modules["cosil.imitation.cosil_update"]  # the package re-exports a function
    real = module.sail_reward
    # Only the compiled functions that trace this reward are dropped; the worker's other
    # functions keep their compiled code (JAX's shared trace-argument cache is emptied too).
    # Had one kept the real reward, this check would pass and the test fail.
    traced = (module.cosil_update, module.cosil_update_many, individual_step)
    for fn in traced:
        fn.clear_cache()
    monkeypatch.setattr(module, "sail_reward", lambda *args: -real(*args))
    yield
    for fn in traced:
        fn.clear_cache()


@pytest.mark.slow
def test_coil_gets_more_expert_like_and_q_il_ranks_expert_transitions_first():
    check = imitation_check(seed=0)
    assert check.gait_distance > 1.5 > 3 * check.random_distance, "the gait is not competent"
    assert check.rise > MIN_RISE, check
    assert check.auc > MIN_AUC, check


@pytest.mark.slow  # recompiles the update (about 20 s): kept, the check's only negative control
def test_the_check_fails_when_the_imitation_reward_is_negated(flipped_il_reward):
    check = imitation_check(seed=0)
    assert check.rise < MIN_RISE and check.auc < MIN_AUC, check
