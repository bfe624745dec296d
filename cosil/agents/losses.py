"""The SAC losses (paper Sec. 3.4): Eq. 12's soft TD target and critic loss, Eq. 13's policy
loss, automatic entropy tuning, the SAIL policy prior and the Polyak target update.

Pure functions of arrays; :mod:`cosil.agents.sac` composes them into one update step.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

Params = Any


def soft_td_target(
    reward: jax.Array,
    done: jax.Array,
    next_q_min: jax.Array,
    next_logp: jax.Array,
    gamma: float,
    alpha: jax.Array,
) -> jax.Array:
    """Eq. (12) target: r + gamma (1 - done) (min_k Q_k(s', a') - alpha log pi(a' | s'))."""
    return reward + gamma * (1.0 - done) * (next_q_min - alpha * next_logp)


def critic_td_loss(q: jax.Array, target: jax.Array) -> jax.Array:
    """Eq. (12): 1/2 (Q_k - y)^2, summed over the twins k (axis 0), mean over the batch."""
    return jnp.mean(jnp.sum(0.5 * (q - jax.lax.stop_gradient(target)) ** 2, axis=0))


def policy_loss(
    min_q_rl: jax.Array,
    min_q_il: jax.Array | None,
    logp: jax.Array,
    omega: float,
    alpha: jax.Array,
) -> jax.Array:
    """Eq. (13), as a loss to minimise: alpha log pi - [(1 - w) min Q_RL + w min Q_IL]."""
    q = min_q_rl if min_q_il is None or omega == 0 else (1 - omega) * min_q_rl + omega * min_q_il
    return jnp.mean(alpha * logp - q)


def alpha_loss(log_alpha: jax.Array, logp: jax.Array, target_entropy: float) -> jax.Array:
    """Automatic entropy tuning (Haarnoja et al. 2018b): -log_alpha (log pi + H_target)."""
    return -jnp.mean(log_alpha * jax.lax.stop_gradient(logp + target_entropy))


def polyak(target: Params, online: Params, tau: float) -> Params:
    """target <- tau * online + (1 - tau) * target."""
    return jax.tree_util.tree_map(lambda t, o: t + tau * (o - t), target, online)


def policy_prior_loss(policy_action: jax.Array, prior_action: jax.Array) -> jax.Array:
    """SAIL policy prior: squared distance of the policy mean action to the prior's action."""
    return jnp.mean(jnp.sum((policy_action - jax.lax.stop_gradient(prior_action)) ** 2, -1))
