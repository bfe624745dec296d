"""The learning side of Algorithm 1: the agents' configs and the compiled update paths.

A :class:`Learner` holds no training state; it takes the SAC and SAIL configs of a
:class:`CoDesignConfig` (sized from the environment) and offers pure update steps over explicit
states:

* ``individual_updates``: lines 8-11 (SAIL critic, both critics, policy), fused per update;
* ``population_updates``: lines 14-17, with the SAIL critic held fixed;
* ``sail_pretrain``: the SAIL critic's offline updates after a design change (Table 3);
* ``episode_imitation_return``: an episode's imitation return under the current critic.

With omega = omega_opt = 0 (Co-Adaptation) no imitation state exists and every call is plain
SAC.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

import cosil
from cosil.agents import (
    ReplayBuffer,
    SACConfig,
    SACState,
    act,
    init_sac,
    policy_mean_q,
    sac_update_many,
    sample_mixed,
)
from cosil.coadapt.config import CoDesignConfig
from cosil.imitation import Demonstrations, SailConfig, SailState, init_sail, sail_update_many
from cosil.imitation.cosil_update import cosil_update_many
from cosil.imitation.sail import sail_reward, transitions


@partial(jax.jit, static_argnames=("sac_config", "sail_config"), donate_argnums=0)
def population_update_many(
    state: SACState,
    sail_params: dict,
    batches: dict,
    experts: dict,
    sac_config: SACConfig,
    sail_config: SailConfig,
) -> tuple[SACState, dict]:
    """K population updates (Algorithm 1, lines 14-17): r_IL from a fixed SAIL critic."""
    expert_x = transitions(experts["feat"], experts["next_feat"])
    il = jax.vmap(lambda f, nf, ex: sail_reward(sail_params, f, nf, ex, sail_config))(
        batches["feat"], batches["next_feat"], expert_x
    )
    return sac_update_many(state, dict(batches, il_reward=il), sac_config)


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
        copy = jax.tree_util.tree_map(lambda x: jnp.array(x, copy=True), state)
        return copy.replace(rng=key)

    # ------------------------------------------------------------------------ acting
    def act(self, state: SACState, obs: np.ndarray, key: np.ndarray, deterministic=False):
        # numpy in, numpy out: a jnp.asarray per step costs more than the policy itself.
        action = act(state, np.asarray(obs, np.float32), key, self.sac, deterministic)
        return np.asarray(action, dtype=np.float64)

    # ----------------------------------------------------------------------- updates
    def _batches(self, rng: np.random.Generator, k: int, C: ReplayBuffer, P: ReplayBuffer) -> dict:
        p = self.config.schedule.individual_p_fraction
        if p > 0 and len(P) > 0:
            return sample_mixed([C, P], [1 - p, p], rng, self.sac.batch_size, k)
        return C.sample_stacked(rng, k, self.sac.batch_size)

    def individual_updates(
        self,
        state: SACState,
        sail: SailState | None,
        demos: Demonstrations | None,
        rng: np.random.Generator,
        k: int,
        C: ReplayBuffer,
        P: ReplayBuffer,
        imitate: bool,
    ) -> tuple[SACState, SailState | None, dict]:
        """k updates of the individual agent on C (Algorithm 1, lines 8-11)."""
        batches = self._batches(rng, k, C, P)
        if imitate:
            experts = demos.sample(rng, self.sail.batch_size, k)
            state, sail, metrics = cosil_update_many(
                state, sail, batches, experts, self.sac, self.sail
            )
        else:
            state, metrics = sac_update_many(state, batches, self.sac_rl_only)
        return state, sail, metrics

    def population_updates(
        self,
        state: SACState,
        sail: SailState | None,
        demos: Demonstrations | None,
        rng: np.random.Generator,
        n: int,
        P: ReplayBuffer,
        chunk: int = 500,
        imitate: bool = True,
    ) -> tuple[SACState, dict]:
        """n updates of the population agent on P (lines 14-17), in compiled chunks of one
        size (n rounds up to whole chunks, so one compiled function serves every design);
        ``imitate=False``: plain SAC (the bootstrap designs)."""
        metrics: dict = {}
        done, k = 0, max(1, min(chunk, n))
        while done < n:
            batches = P.sample_stacked(rng, k, self.sac.batch_size)
            if self.use_il and imitate:
                experts = demos.sample(rng, self.sail.batch_size, k)
                state, metrics = population_update_many(
                    state, sail.params, batches, experts, self.sac, self.sail
                )
            else:
                state, metrics = sac_update_many(state, batches, self.sac_rl_only)
            done += k
        return state, metrics

    def sail_pretrain(
        self,
        sail: SailState,
        demos: Demonstrations,
        rng: np.random.Generator,
        P: ReplayBuffer,
        chunk: int = 1000,
    ) -> tuple[SailState, dict]:
        """The SAIL critic's offline updates on P against D after a design change."""
        metrics: dict = {}
        n, b = self.sail.pretrain_updates, self.sail.batch_size
        done, k = 0, max(1, min(chunk, n))
        while done < n:
            idx = P.sample_indices(rng, (k, b))
            agent = transitions(P.arrays["feat"][idx], P.arrays["next_feat"][idx])
            expert = demos.sample(rng, b, k)
            expert = transitions(expert["feat"], expert["next_feat"])
            key = jnp.asarray(rng.integers(0, 2**32, size=2, dtype=np.uint32))
            sail, metrics = sail_update_many(sail, agent, expert, key, self.sail)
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
    """The (unwrapped) environment of ``config``'s robot with its marker sets."""
    return cosil.envs.make(config.robot, markers=config.imitation.markers).unwrapped


def learner_for(config: CoDesignConfig) -> Learner:
    """The learner of ``config``, sized from its environment."""
    env = make_env(config)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    return Learner(config, obs_dim, act_dim, env.default_design.size)
