"""The learning side of Algorithm 1: the agents' configs and the compiled update paths.

A :class:`Learner` holds no training state; it takes the SAC and SAIL configs of a
:class:`CoDesignConfig` (sized from the environment) and offers pure update steps over explicit
states:

* ``individual_step``: lines 6-11 for one env step (the transition into C, the SAIL critic,
  both critics and the policy, the next action) in one compiled call, C on the device;
* ``population_updates``: lines 14-17, with the SAIL critic held fixed;
* ``sail_pretrain``: the SAIL critic's offline updates after a design change (Table 3);
* ``episode_imitation_return``: an episode's imitation return under the current critic.

With omega = omega_opt = 0 (Co-Adaptation) no imitation state exists and every call is plain
SAC.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

import cosil
from cosil.agents import SACConfig, SACState, act, init_sac, policy_mean_q, sac_update_many
from cosil.agents.device_replay import (
    DeviceBuffer,
    DeviceReplay,
    add_row,
    mixed_counts,
    sample_own_and_all,
    sample_union,
    unpack_row,
)
from cosil.agents.device_replay import sample as sample_rows
from cosil.agents.transfer import device_copies, to_device
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.diagnostics import accumulate
from cosil.imitation import Demonstrations, SailConfig, SailState, init_sail, sail_update_many
from cosil.imitation.cosil_update import cosil_update_many
from cosil.imitation.demos import DeviceDemos, sample_demos
from cosil.imitation.sail import sail_reward, transitions


@dataclass(frozen=True)
class StepSettings:
    """What a compiled individual step needs to know statically (hashable)."""

    sac: SACConfig
    sac_rl_only: SACConfig
    sail: SailConfig
    k: int  # updates per update call
    counts: tuple[int, ...]  # batch rows from C (and P)


@partial(jax.jit, static_argnames=("s", "update", "imitate"), donate_argnums=(0, 1, 3, 8))
def individual_step(
    agent: SACState,
    sail: SailState | None,
    C: DeviceBuffer,
    stage: DeviceBuffer,
    P: DeviceBuffer | None,
    demos: DeviceDemos | None,
    row: jax.Array,
    key: jax.Array,
    diag: jax.Array,
    s: StepSettings,
    update: bool,
    imitate: bool,
) -> tuple[SACState, SailState | None, DeviceBuffer, jax.Array, jax.Array]:
    """One env step of the individual agent in one compiled call (Algorithm 1, lines 6-11):
    the transition joins C (its staging part, ``stage``); ``update``: k updates on batches
    sampled on the device from all of C (and P), their metrics added into ``diag``
    (:func:`~cosil.coadapt.diagnostics.accumulate`); then the action for ``row["next_obs"]``
    from the updated policy, always (it costs a forward pass; a variant without it would be
    one more compilation of the whole update). ``row``: the transition as one vector
    (:func:`~cosil.agents.device_replay.pack_row`). Returns the new ``stage`` and ``diag``;
    C is only read."""
    row = unpack_row(row, stage)
    stage = add_row(stage, row)
    k_batch, k_expert, k_act = jax.random.split(key, 3)
    if update:
        if P is None:
            batches = sample_union(C, stage, k_batch, (s.k, s.sac.batch_size))
        else:
            batches = sample_own_and_all(C, stage, P, s.counts, k_batch, s.k)
        if imitate:
            experts = sample_demos(demos, k_expert, (s.k, s.sail.batch_size))
            agent, sail, metrics = cosil_update_many(agent, sail, batches, experts, s.sac, s.sail)
        else:
            agent, metrics = sac_update_many(agent, batches, s.sac_rl_only)
        diag = accumulate(diag, metrics)
    action = act(agent, row["next_obs"], k_act, s.sac)
    return agent, sail, stage, action, diag


@partial(jax.jit, static_argnames=("sac_config", "sail_config", "k", "imitate"), donate_argnums=0)
def population_update_many(
    state: SACState,
    sail_params: dict | None,
    P: DeviceBuffer,
    demos: DeviceDemos | None,
    key: jax.Array,
    sac_config: SACConfig,
    sail_config: SailConfig,
    k: int,
    imitate: bool,
) -> tuple[SACState, dict]:
    """K population updates on batches of P (Algorithm 1, lines 14-17); ``imitate``: r_IL
    from the fixed SAIL critic against D."""
    k_batch, k_expert = jax.random.split(key)
    batches = sample_rows(P, k_batch, (k, sac_config.batch_size))
    if imitate:
        experts = sample_demos(demos, k_expert, (k, sail_config.batch_size))
        expert_x = transitions(experts["feat"], experts["next_feat"])
        il = jax.vmap(lambda f, nf, ex: sail_reward(sail_params, f, nf, ex, sail_config))(
            batches["feat"], batches["next_feat"], expert_x
        )
        batches = dict(batches, il_reward=il)
    return sac_update_many(state, batches, sac_config)


@partial(jax.jit, static_argnames=("sail_config", "k"), donate_argnums=0)
def sail_pretrain_many(
    sail: SailState, P: DeviceBuffer, demos: DeviceDemos, key: jax.Array, sail_config, k: int
) -> tuple[SailState, dict]:
    """K SAIL critic updates on transitions of P against D (Table 3's pre-training)."""
    k_agent, k_expert, k_gp = jax.random.split(key, 3)
    b = sail_config.batch_size
    agent = sample_rows(P, k_agent, (k, b))
    expert = sample_demos(demos, k_expert, (k, b))
    agent_x = transitions(agent["feat"], agent["next_feat"])
    expert_x = transitions(expert["feat"], expert["next_feat"])
    return sail_update_many(sail, agent_x, expert_x, k_gp, sail_config)


def _host_key(rng: np.random.Generator) -> jax.Array:
    """A JAX key drawn from the run's numpy generator (one per compiled call)."""
    return to_device(rng.integers(0, 2**32, size=2, dtype=np.uint32))


@partial(jax.jit, static_argnames="sail_config")
def _episode_il_return(
    sail_params: dict,
    feats: jax.Array,
    length: jax.Array,
    expert_x: jax.Array,
    sail_config: SailConfig,
) -> jax.Array:
    """Sum of Eq. (10) over the first ``length`` transitions of zero-padded features."""
    rewards = sail_reward(sail_params, feats[:-1], feats[1:], expert_x, sail_config)
    return jnp.sum(jnp.where(jnp.arange(rewards.shape[0]) < length, rewards, 0.0))


@dataclass(frozen=True)
class PopulationQ:
    """Eq. (14)'s inner term for the design optimiser: ``q(state, obs)``, hashable so that
    every design step reuses one compiled optimiser (the state is a traced argument)."""

    sac: SACConfig

    def __call__(self, state: SACState, obs: jax.Array) -> tuple[jax.Array, jax.Array | None]:
        return policy_mean_q(state, obs, self.sac)


class Learner:
    """SAC/SAIL configs of a run and the update paths over explicit states."""

    def __init__(self, config: CoDesignConfig, obs_dim: int, act_dim: int, design_dim: int):
        self.config = config
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.sac = config.sac
        # The bootstrap designs are trained with standard SAC (Sec. 4.1): omega = 0.
        self.sac_rl_only = replace(self.sac, omega=0.0)
        self.use_il = config.uses_imitation
        self.sail = replace(config.sail, design_dim=design_dim)

    # ------------------------------------------------------------------------- states
    def init_agent(self, key: jax.Array) -> SACState:
        return init_sac(key, self.obs_dim, self.act_dim, self.sac, use_il=self.use_il)

    def init_expert(self, key: jax.Array) -> SACState:
        """A plain SAC agent (env reward only) for the expert."""
        return init_sac(key, self.obs_dim, self.act_dim, self.sac_rl_only, use_il=False)

    def init_sail(self, key: jax.Array, feat_dim: int) -> SailState | None:
        if not self.use_il:
            return None
        return init_sail(key, feat_dim, self.sail, act_dim=self.act_dim)

    @staticmethod
    def copy_agent(state: SACState, key: jax.Array) -> SACState:
        """A deep copy with its own random key ``key``: the copy must not replay the random
        numbers of the agent it was copied from. (Updates donate their input, so the copy
        must not alias the original's buffers.)"""
        copy = device_copies(state)
        return copy.replace(rng=key)

    # ------------------------------------------------------------------------ acting
    def act(self, state: SACState, obs: np.ndarray, key: np.ndarray, deterministic=False):
        # numpy in, numpy out: a jnp.asarray per step costs more than the policy itself.
        action = act(state, np.asarray(obs, np.float32), key, self.sac, deterministic)
        return np.asarray(action, dtype=np.float64)

    # ----------------------------------------------------------------------- updates
    @functools.cached_property
    def step_settings(self) -> StepSettings:
        schedule = self.config.schedule
        p = schedule.individual_p_fraction
        b = self.sac.batch_size
        counts = mixed_counts(b, [1 - p, p]) if p > 0 else (b,)
        k = schedule.update_every * schedule.updates_per_step
        return StepSettings(self.sac, self.sac_rl_only, self.sail, k, counts)

    def demos_on_device(self, demos: Demonstrations | None) -> DeviceDemos | None:
        if demos is None:
            return None
        # One fixed shape for every D of the run: episodes have at most max_episode_steps
        # transitions (longer stand-ins, e.g. in benchmarks, get a larger shape).
        longest = max(len(e) - 1 for e in demos.episodes)
        return demos.on_device(len(demos) * max(self.config.schedule.max_episode_steps, longest))

    def population_updates(
        self,
        state: SACState,
        sail: SailState | None,
        demos: Demonstrations | None,
        rng: np.random.Generator,
        n: int,
        P: DeviceReplay,
        chunk: int = 500,
        imitate: bool = True,
    ) -> tuple[SACState, dict]:
        """n updates of the population agent on P (lines 14-17), in compiled chunks of one
        size (n rounds up to whole chunks, so one compiled function serves every design);
        ``imitate=False``: plain SAC (the bootstrap designs)."""
        metrics: dict = {}
        done, k = 0, max(1, min(chunk, n))
        imitate = self.use_il and imitate
        config = self.sac if imitate else self.sac_rl_only
        params = sail.params if imitate else None
        device_demos = self.demos_on_device(demos) if imitate else None
        while done < n:
            state, metrics = population_update_many(
                state, params, P.buf, device_demos, _host_key(rng), config, self.sail, k, imitate
            )
            done += k
        return state, metrics

    def sail_pretrain(
        self,
        sail: SailState,
        demos: Demonstrations,
        rng: np.random.Generator,
        P: DeviceReplay,
        chunk: int = 1000,
    ) -> tuple[SailState, dict]:
        """The SAIL critic's offline updates on P against D after a design change."""
        metrics: dict = {}
        n = self.sail.pretrain_updates
        done, k = 0, max(1, min(chunk, n))
        device_demos = self.demos_on_device(demos)
        while done < n:
            sail, metrics = sail_pretrain_many(
                sail, P.buf, device_demos, _host_key(rng), self.sail, k
            )
            done += k
        return sail, metrics

    def episode_imitation_return(
        self, sail: SailState, demos: Demonstrations, feats: np.ndarray, rng: np.random.Generator
    ) -> float:
        """Sum of Eq. (10) over an episode's feature transitions (unnormalised)."""
        expert = demos.sample(rng, self.sail.batch_size)
        expert_x = transitions(expert["feat"], expert["next_feat"])
        padded = np.zeros((self.config.schedule.max_episode_steps + 1, feats.shape[1]), np.float32)
        padded[: len(feats)] = feats
        total = _episode_il_return(sail.params, padded, len(feats) - 1, expert_x, self.sail)
        return float(total)


def make_env(config: CoDesignConfig) -> cosil.envs.CoDesignEnv:
    """The (unwrapped) environment of ``config``'s robot with its marker sets and design box."""
    return cosil.envs.make(
        config.robot, markers=config.imitation.markers, design_bounds=config.design.bounds
    ).unwrapped


def learner_for(config: CoDesignConfig) -> Learner:
    """The learner of ``config``, sized from its environment."""
    env = make_env(config)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    return Learner(config, obs_dim, act_dim, env.default_design.size)
