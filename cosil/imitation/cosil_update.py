"""The fused CoSIL update: SAIL critic step, imitation reward (Eq. 10) and SAC step in one call.

Per update: the SAIL critic takes one WGAN-GP step on the first ``sail_config.batch_size`` rows of
the SAC batch (a uniform sample itself) against the expert batch; the updated rho then gives the
raw imitation reward of all SAC rows (Algorithm 1, lines 9-11), which the SAC step normalises
with the il normaliser. With omega = 0 use :func:`cosil.agents.sac.sac_update` instead: nothing
of SAIL is needed.
"""

from __future__ import annotations

from functools import partial

import jax

from cosil.agents.sac import Batch, SACConfig, SACState, sac_step, scan_updates
from cosil.imitation.sail import (
    SailConfig,
    SailState,
    prior_action,
    prior_step,
    sail_reward,
    sail_step,
    transitions,
)


def _cosil_step(
    carry: tuple[SACState, SailState],
    batch: Batch,
    expert: Batch,
    sac_config: SACConfig,
    sail_config: SailConfig,
) -> tuple[tuple[SACState, SailState], dict]:
    sac_state, sail_state = carry
    if not sac_state.has_il or sac_config.omega == 0:
        raise ValueError(
            f"cosil_update needs il critics and omega > 0 (omega={sac_config.omega}); "
            "use sac_update for the rl-only baseline"
        )
    rng, k_sail = jax.random.split(sail_state.rng)
    sail_state = sail_state.replace(rng=rng)
    n = sail_config.batch_size
    agent_x = transitions(batch["feat"][:n], batch["next_feat"][:n])
    expert_x = transitions(expert["feat"], expert["next_feat"])
    sail_state, m_sail = sail_step(sail_state, agent_x, expert_x, k_sail, sail_config)
    il_reward = sail_reward(
        sail_state.params, batch["feat"], batch["next_feat"], expert_x, sail_config
    )
    batch = dict(batch, il_reward=jax.lax.stop_gradient(il_reward))
    if sail_config.use_prior:
        d = sail_config.design_dim
        design = batch["obs"][..., batch["obs"].shape[-1] - d :]
        prior, m_prior = prior_step(
            sail_state.prior,
            batch["feat"],
            batch["next_feat"],
            design,
            batch["action"],
            expert["feat"],
            expert["next_feat"],
            sail_config,
        )
        sail_state = sail_state.replace(prior=prior)
        batch["prior_action"] = prior_action(
            prior, batch["feat"], design, sail_config, batch["action"].shape[-1]
        )
        m_sail.update(m_prior)
    sac_state, m_sac = sac_step(sac_state, batch, sac_config)
    m_sac.update(m_sail)
    return (sac_state, sail_state), m_sac


@partial(jax.jit, static_argnames=("sac_config", "sail_config"), donate_argnums=(0, 1))
def cosil_update(
    sac_state: SACState,
    sail_state: SailState,
    batch: Batch,
    expert: Batch,
    sac_config: SACConfig,
    sail_config: SailConfig,
) -> tuple[SACState, SailState, dict]:
    """One CoSIL update. ``batch``: obs, action, reward, next_obs, done, feat, next_feat
    (256 rows); ``expert``: feat, next_feat (64 rows). Both states are donated."""
    (s, t), m = _cosil_step((sac_state, sail_state), batch, expert, sac_config, sail_config)
    return s, t, m


@partial(jax.jit, static_argnames=("sac_config", "sail_config"), donate_argnums=(0, 1))
def cosil_update_many(
    sac_state: SACState,
    sail_state: SailState,
    batches: Batch,
    experts: Batch,
    sac_config: SACConfig,
    sail_config: SailConfig,
) -> tuple[SACState, SailState, dict]:
    """K CoSIL updates in one compiled call; inputs carry a leading K axis."""
    (s, t), m = scan_updates(
        lambda c, xs: _cosil_step(c, xs[0], xs[1], sac_config, sail_config),
        (sac_state, sail_state),
        (batches, experts),
    )
    return s, t, m
