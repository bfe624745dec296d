"""Learning diagnostics: what the updates of an episode and a design did, as plain numbers.

The update steps already compute their metrics (:func:`cosil.agents.sac.sac_step`,
:func:`cosil.imitation.sail.sail_step`); this module keeps them. During an episode the compiled
individual step adds each update call's metrics into a small device array (:func:`accumulate`),
read once at the episode's end (:func:`episode_means`), so diagnostics cost no host-device copy
per step. Population updates and SAIL pre-training report their last update's metrics once per
design (:func:`last_values`).

Keys (each a mean over the episode's update calls, or the value at the last update):

=====================  ==========================================================
``q_rl``, ``q_il``     mean Q of the batch under the twin RL / IL critics
``critic_loss_*``      TD loss of each stream's critics (Eq. 12)
``policy_loss``        Eq. 13's loss; ``entropy``: -mean log pi; ``alpha``
``reward_*``           mean and std of the normalised reward per stream (Sec. 3.4)
``raw_reward_*``       mean and std of the reward before normalising (env; Eq. 10)
``sail_w_distance``    the SAIL critic's Wasserstein estimate; ``sail_gp``: its penalty
=====================  ==========================================================
"""

from __future__ import annotations

from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from cosil.agents.transfer import to_device

UPDATE_KEYS: tuple[str, ...] = (
    "q_rl",
    "q_il",
    "critic_loss_rl",
    "critic_loss_il",
    "policy_loss",
    "entropy",
    "alpha",
    "reward_rl",
    "reward_rl_std",
    "raw_reward_rl",
    "raw_reward_rl_std",
    "reward_il",
    "reward_il_std",
    "raw_reward_il",
    "raw_reward_il_std",
    "sail_w_distance",
    "sail_gp",
)
PRETRAIN_KEYS: tuple[str, ...] = ("sail_w_distance", "sail_gp")
DEMO_KEYS: tuple[str, ...] = (
    "demo_return_min",
    "demo_return_mean",
    "demo_return_max",
    "demo_replaced",
    "demo_replaced_total",
)
#: The columns of ``diagnostics.csv``, one row per episode.
DIAGNOSTIC_FIELDS: tuple[str, ...] = (
    "design_id",
    "episode",
    "online_updates",
    *(f"online_{k}" for k in UPDATE_KEYS),
    *(f"pop_{k}" for k in UPDATE_KEYS),
    *(f"pretrain_{k}" for k in PRETRAIN_KEYS),
    *DEMO_KEYS,
    "surrogate_rank_corr",
)


def zeros() -> jax.Array:
    """An empty accumulator: row 0 sums, row 1 counts, a column per :data:`UPDATE_KEYS`."""
    return to_device(np.zeros((2, len(UPDATE_KEYS)), np.float32))


def accumulate(acc: jax.Array, metrics: Mapping[str, jax.Array]) -> jax.Array:
    """``acc`` plus one update call's metrics (traced; keys absent from ``metrics`` add 0 to
    both rows). One add over the whole array: a scatter per key costs a kernel each."""
    zero = jnp.zeros((), jnp.float32)
    values = [jnp.asarray(metrics[k], jnp.float32) if k in metrics else zero for k in UPDATE_KEYS]
    present = np.asarray([k in metrics for k in UPDATE_KEYS], np.float32)
    return acc + jnp.stack([jnp.stack(values), jnp.asarray(present)])


def episode_means(acc: jax.Array, prefix: str = "online_") -> dict[str, float | None]:
    """Per key the mean over the accumulated calls (None where none reported it)."""
    sums, counts = np.asarray(acc, np.float64)
    return {
        prefix + key: (float(s / c) if c > 0 else None)
        for key, s, c in zip(UPDATE_KEYS, sums, counts, strict=True)
    }


def last_values(
    metrics: Mapping[str, jax.Array], keys: tuple[str, ...], prefix: str
) -> dict[str, float | None]:
    """The values of ``keys`` in ``metrics`` as floats, one device read (None where absent)."""
    host = jax.device_get({k: metrics[k] for k in keys if k in metrics})
    return {prefix + k: (float(host[k]) if k in host else None) for k in keys}


def demo_stats(returns: np.ndarray | None, replaced: int, total: int) -> dict[str, float | None]:
    """The demonstrations' returns (min/mean/max of D) and replacements (Sec. 3.6)."""
    if returns is None or len(returns) == 0:
        return dict.fromkeys(DEMO_KEYS)
    r = np.asarray(returns, np.float64)
    return {
        "demo_return_min": float(r.min()),
        "demo_return_mean": float(r.mean()),
        "demo_return_max": float(r.max()),
        "demo_replaced": float(replaced),
        "demo_replaced_total": float(total),
    }
