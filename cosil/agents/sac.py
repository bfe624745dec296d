"""SAC with reward-specific twin critics (paper Sec. 3.4, Eqs. 12-13, Table 2).

Pure jitted updates over an explicit :class:`SACState`; the losses themselves are in
:mod:`cosil.agents.losses`. Reward streams: ``rl`` (environment reward) and, when the state was
built with ``use_il=True``, ``il`` (imitation reward). The critics of all active streams run
fused as one stacked ensemble (4 members for CoSIL).

omega = 0 never touches the ``il`` stream (no il forward, no il optimiser step), so the
Co-Adaptation baseline costs what plain SAC costs. omega = 1 is pure imitation for the policy;
the rl critics are still trained (Eq. 14 may weigh them in the design objective).
"""

from __future__ import annotations

from functools import partial
from numbers import Integral
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from cosil.agents.losses import (
    alpha_loss,
    critic_td_loss,
    policy_loss,
    policy_prior_loss,
    polyak,
    soft_td_target,
)
from cosil.agents.networks import CriticEnsemble, GaussianPolicy, ensemble_apply, squashed_sample
from cosil.agents.normalizer import NormalizerState, init_normalizer, normalize
from cosil.agents.sac_config import SACConfig
from cosil.agents.transfer import device_copies

Batch = dict[str, jax.Array]
Params = Any


@struct.dataclass
class SACState:
    """Everything an SAC agent learns. ``critic``/``target``/``critic_opt`` are dicts keyed by
    stream name (``rl`` and optionally ``il``); each critic is a 2-member CriticEnsemble."""

    policy: Params
    policy_opt: optax.OptState
    critic: dict[str, Params]
    target: dict[str, Params]
    critic_opt: dict[str, optax.OptState]
    log_alpha: jax.Array
    alpha_opt: optax.OptState
    norm: dict[str, NormalizerState]
    rng: jax.Array
    step: jax.Array
    obs_dim: int = struct.field(pytree_node=False, default=0)
    act_dim: int = struct.field(pytree_node=False, default=0)

    @property
    def has_il(self) -> bool:
        return "il" in self.critic


# ---------------------------------------------------------------- construction


def _policy_net(cfg: SACConfig, act_dim: int) -> GaussianPolicy:
    return GaussianPolicy(cfg.hidden_sizes, act_dim, cfg.log_std_min, cfg.log_std_max)


def _critic_net(cfg: SACConfig) -> CriticEnsemble:
    return CriticEnsemble(cfg.hidden_sizes, n=2)


def _critic_tx(cfg: SACConfig) -> optax.GradientTransformation:
    parts = [] if cfg.grad_clip_norm is None else [optax.clip_by_global_norm(cfg.grad_clip_norm)]
    if cfg.q_weight_decay > 0:
        parts.append(optax.add_decayed_weights(cfg.q_weight_decay))
    parts.append(optax.adam(cfg.lr))
    return optax.chain(*parts)


def _policy_tx(cfg: SACConfig) -> optax.GradientTransformation:
    parts = [] if cfg.grad_clip_norm is None else [optax.clip_by_global_norm(cfg.grad_clip_norm)]
    parts.append(optax.adam(cfg.lr))
    return optax.chain(*parts)


def _alpha_tx(cfg: SACConfig) -> optax.GradientTransformation:
    return optax.adam(cfg.lr)


def init_sac(
    key: jax.Array, obs_dim: int, act_dim: int, config: SACConfig, use_il: bool = False
) -> SACState:
    """Initialise policy, critics (rl, and il if use_il), targets, optimisers and normalisers."""
    if obs_dim <= 0 or act_dim <= 0:
        raise ValueError(f"obs_dim={obs_dim}, act_dim={act_dim}; both must be > 0")
    if config.omega > 0 and not use_il:
        raise ValueError(f"SACConfig.omega={config.omega} > 0 needs use_il=True")
    state = _build_sac(key, obs_dim, act_dim, config, use_il)
    # Distinct buffers for every leaf, so the donating updates never see an aliased input.
    return device_copies(state)


@partial(jax.jit, static_argnames=("obs_dim", "act_dim", "config", "use_il"))
def _build_sac(
    key: jax.Array, obs_dim: int, act_dim: int, config: SACConfig, use_il: bool
) -> SACState:
    # One compiled initialiser: eager flax init would compile every layer shape separately.
    streams = ("rl", "il") if use_il else ("rl",)
    k_pol, k_rl, k_il, k_rng = jax.random.split(key, 4)
    obs0, act0 = jnp.zeros((1, obs_dim)), jnp.zeros((1, act_dim))
    policy = _policy_net(config, act_dim).init(k_pol, obs0)
    ckeys = {"rl": k_rl, "il": k_il}
    critic = {s: _critic_net(config).init(ckeys[s], obs0, act0) for s in streams}
    log_alpha = jnp.asarray(jnp.log(jnp.maximum(config.alpha, 1e-8)), jnp.float32)
    state = SACState(
        policy=policy,
        policy_opt=_policy_tx(config).init(policy),
        critic=critic,
        target=jax.tree_util.tree_map(jnp.array, critic),
        critic_opt={s: _critic_tx(config).init(critic[s]) for s in streams},
        log_alpha=log_alpha,
        alpha_opt=_alpha_tx(config).init(log_alpha),
        norm={s: init_normalizer() for s in streams},
        rng=k_rng,
        step=jnp.zeros((), jnp.int32),
        obs_dim=obs_dim,
        act_dim=act_dim,
    )
    return state


# ---------------------------------------------------------------- helpers


def active_streams(state: SACState, config: SACConfig) -> tuple[str, ...]:
    """Streams the update computes: the il stream only when it exists and omega > 0."""
    if config.omega > 0 and not state.has_il:
        raise ValueError(f"SACConfig.omega={config.omega} > 0 but the state has no il critics")
    return ("rl", "il") if state.has_il and config.omega > 0 else ("rl",)


def _policy_dist(cfg: SACConfig, act_dim: int, policy: Params, obs: jax.Array):
    return _policy_net(cfg, act_dim).apply(policy, obs)


def _stream_min(q: jax.Array, n_streams: int) -> jax.Array:
    """(2 S, B) fused ensemble output -> (S, B) clipped double-Q per stream."""
    return jnp.min(q.reshape(n_streams, 2, -1), axis=1)


def alpha_value(state: SACState, config: SACConfig) -> jax.Array:
    return jnp.exp(state.log_alpha) if config.auto_entropy else jnp.asarray(config.alpha)


# ---------------------------------------------------------------- update


def _normalised_rewards(
    state: SACState, batch: Batch, config: SACConfig, streams: tuple[str, ...]
) -> tuple[dict[str, NormalizerState], dict[str, jax.Array]]:
    norm = dict(state.norm)
    rewards = {}
    norm["rl"], rewards["rl"] = normalize(
        state.norm["rl"], batch["reward"] * config.rl_reward_scale, config.rl_norm
    )
    if "il" in streams:
        if "il_reward" not in batch:
            raise ValueError("batch has no 'il_reward'; use cosil_update or add it (omega > 0)")
        norm["il"], rewards["il"] = normalize(state.norm["il"], batch["il_reward"], config.il_norm)
    return norm, rewards


def sac_step(state: SACState, batch: Batch, config: SACConfig) -> tuple[SACState, dict]:
    """One SAC update of every active stream, unjitted (``sac_update`` and the fused CoSIL
    update call it inside their compiled functions). In order:

    1. each stream's raw rewards normalised by its normaliser (Sec. 3.4: z-scores; running
       statistics, the batch's own, or none, as ``rl_norm``/``il_norm`` say);
    2. the Eq. (12) soft TD targets of all streams, from the target critics at a' ~ pi(s');
    3. one optimiser step of all twin critics on those targets (one stacked ensemble call);
    4. one policy step on Eq. (13), (1 - omega) min Q_RL + omega min Q_IL - alpha log pi,
       with the freshly updated critics (plus the SAIL prior term when the batch has one);
    5. the temperature step (``auto_entropy``) and Polyak averaging of the target critics.

    ``batch`` holds obs (design appended), action, reward, next_obs, done and, for the ``il``
    stream, il_reward. Returns the new state and the metrics (losses, mean Q, entropy, alpha,
    the normalised and raw rewards' means and spreads).
    """
    streams = active_streams(state, config)
    n_s = len(streams)
    act_dim = state.act_dim
    rng, k_next, k_pi = jax.random.split(state.rng, 3)
    alpha = alpha_value(state, config)
    done = batch["done"].astype(jnp.float32)
    norm, rewards = _normalised_rewards(state, batch, config, streams)
    reward = jnp.stack([rewards[s] for s in streams])  # (S, B)

    # Eq. (12) targets for all active streams in one fused target-ensemble call.
    mean_n, log_std_n = _policy_dist(config, act_dim, state.policy, batch["next_obs"])
    next_a, next_logp = squashed_sample(mean_n, log_std_n, k_next)
    q_next = ensemble_apply([state.target[s] for s in streams], batch["next_obs"], next_a)
    target = soft_td_target(reward, done, _stream_min(q_next, n_s), next_logp, config.gamma, alpha)

    critic, critic_opt, c_losses, q_means = _critic_update(state, batch, target, streams, config)

    policy, policy_opt, p_loss, logp = _policy_update(
        state, batch, critic, streams, config, k_pi, alpha
    )
    log_alpha, alpha_opt = _alpha_update(state, logp, config)
    tgt = dict(state.target)
    for s in streams:
        tgt[s] = polyak(state.target[s], critic[s], config.tau)

    new_state = state.replace(
        policy=policy,
        policy_opt=policy_opt,
        critic=critic,
        target=tgt,
        critic_opt=critic_opt,
        log_alpha=log_alpha,
        alpha_opt=alpha_opt,
        norm=norm,
        rng=rng,
        step=state.step + 1,
    )
    metrics = {"policy_loss": p_loss, "entropy": -jnp.mean(logp), "alpha": alpha}
    raw = {"rl": batch["reward"], "il": batch.get("il_reward")}
    for i, s in enumerate(streams):
        metrics[f"critic_loss_{s}"] = c_losses[i]
        metrics[f"q_{s}"] = q_means[i]
        metrics[f"reward_{s}"], metrics[f"reward_{s}_std"] = _mean_std(rewards[s])
        metrics[f"raw_reward_{s}"], metrics[f"raw_reward_{s}_std"] = _mean_std(raw[s])
    return new_state, metrics


def _policy_update(
    state: SACState,
    batch: Batch,
    critic: dict[str, Params],
    streams: tuple[str, ...],
    config: SACConfig,
    key: jax.Array,
    alpha: jax.Array,
) -> tuple[Params, optax.OptState, jax.Array, jax.Array]:
    """One policy step on Eq. (13) with the freshly updated ``critic`` (plus the SAIL prior
    term when the batch has one) at temperature ``alpha``: the new policy, its optimiser state,
    the loss and log pi."""
    n_s = len(streams)

    def actor_loss_fn(policy: Params) -> tuple[jax.Array, jax.Array]:
        mean, log_std = _policy_dist(config, state.act_dim, policy, batch["obs"])
        a, logp = squashed_sample(mean, log_std, key)
        q = _stream_min(ensemble_apply([critic[s] for s in streams], batch["obs"], a), n_s)
        loss = policy_loss(q[0], q[1] if n_s > 1 else None, logp, config.omega, alpha)
        if "prior_action" in batch and config.prior_weight > 0:
            loss = loss + config.prior_weight * policy_prior_loss(
                jnp.tanh(mean), batch["prior_action"]
            )
        return loss, logp

    (p_loss, logp), p_grads = jax.value_and_grad(actor_loss_fn, has_aux=True)(state.policy)
    upd, policy_opt = _policy_tx(config).update(p_grads, state.policy_opt, state.policy)
    return optax.apply_updates(state.policy, upd), policy_opt, p_loss, logp


def _critic_update(
    state: SACState, batch: Batch, target: jax.Array, streams: tuple[str, ...], config: SACConfig
) -> tuple[dict, dict, jax.Array, jax.Array]:
    """One step of every active stream's twin critics on its Eq. (12) ``target`` (S, B), in one
    ensemble call; returns the critics, their optimiser states, per-stream losses and mean Q."""
    n_s = len(streams)

    def critic_loss_fn(critic: dict[str, Params]) -> tuple[jax.Array, jax.Array]:
        q = ensemble_apply([critic[s] for s in streams], batch["obs"], batch["action"])
        q = q.reshape(n_s, 2, -1)
        losses = jax.vmap(critic_td_loss)(q, target)  # (S,)
        return jnp.sum(losses), (losses, jnp.mean(q, axis=(1, 2)))

    active = {s: state.critic[s] for s in streams}
    (_, (c_losses, q_means)), c_grads = jax.value_and_grad(critic_loss_fn, has_aux=True)(active)
    tx = _critic_tx(config)
    critic, critic_opt = dict(state.critic), dict(state.critic_opt)
    for s in streams:
        upd, critic_opt[s] = tx.update(c_grads[s], state.critic_opt[s], state.critic[s])
        critic[s] = optax.apply_updates(state.critic[s], upd)
    return critic, critic_opt, c_losses, q_means


def _alpha_update(state: SACState, logp: jax.Array, config: SACConfig) -> tuple[jax.Array, Any]:
    """The entropy temperature's step (``auto_entropy``; else it stays fixed, Table 2)."""
    if not config.auto_entropy:
        return state.log_alpha, state.alpha_opt
    h_target = -float(state.act_dim) if config.target_entropy is None else config.target_entropy
    a_grad = jax.grad(alpha_loss)(state.log_alpha, logp, h_target)
    upd, alpha_opt = _alpha_tx(config).update(a_grad, state.alpha_opt, state.log_alpha)
    return optax.apply_updates(state.log_alpha, upd), alpha_opt


def _mean_std(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    return jnp.mean(x), jnp.std(x)


@partial(jax.jit, static_argnames="config", donate_argnums=0)
def sac_update(state: SACState, batch: Batch, config: SACConfig) -> tuple[SACState, dict]:
    """One SAC update (Eqs. 12-13). ``batch``: obs (design appended), action, reward (raw env
    reward), next_obs, done (terminated, not truncated), and ``il_reward`` (raw) when
    omega > 0; optional ``prior_action``. The input state is donated."""
    return sac_step(state, batch, config)


def scan_updates(step_fn, state, batches):
    def body(carry, b):
        return step_fn(carry, b)

    state, metrics = jax.lax.scan(body, state, batches)
    return state, jax.tree_util.tree_map(lambda m: m[-1], metrics)


@partial(jax.jit, static_argnames="config", donate_argnums=0)
def sac_update_many(state: SACState, batches: Batch, config: SACConfig) -> tuple[SACState, dict]:
    """K SAC updates in one compiled call; every array in ``batches`` has a leading K axis.
    Returns the metrics of the last update."""
    return scan_updates(lambda s, b: sac_step(s, b, config), state, batches)


# ---------------------------------------------------------------- acting / design objective


@partial(jax.jit, static_argnames=("config", "act_dim", "deterministic"))
def _act(
    policy: Params,
    obs: jax.Array,
    key: jax.Array,
    config: SACConfig,
    act_dim: int,
    deterministic: bool,
) -> jax.Array:
    mean, log_std = _policy_dist(config, act_dim, policy, obs)
    if deterministic:
        return jnp.tanh(mean)
    return squashed_sample(mean, log_std, key)[0]


def act(
    state_or_policy: SACState | Params,
    obs: jax.Array,
    key: jax.Array,
    config: SACConfig,
    deterministic: bool = False,
    *,
    act_dim: int | None = None,
) -> jax.Array:
    """Action in [-1, 1] for obs of shape (obs_dim,) or (B, obs_dim); jitted per shape.

    A :class:`SACState` knows its action size; a bare policy parameter tree needs ``act_dim``,
    the environment's action size (``env.action_space.shape[0]``).
    """
    if isinstance(state_or_policy, SACState):
        policy = state_or_policy.policy
        if act_dim not in (None, state_or_policy.act_dim):
            raise ValueError(f"act_dim={act_dim}, but the state's is {state_or_policy.act_dim}")
        act_dim = state_or_policy.act_dim
    else:
        policy = state_or_policy
    if not isinstance(act_dim, Integral) or isinstance(act_dim, bool) or act_dim <= 0:
        raise ValueError(
            f"act_dim={act_dim!r}: acting with a bare policy tree needs act_dim=, the "
            "environment's action size (an integer > 0)"
        )
    return _act(policy, obs, key, config, int(act_dim), deterministic)


def policy_mean_q(
    state: SACState, obs: jax.Array, config: SACConfig
) -> tuple[jax.Array, jax.Array | None]:
    """Inner term of Eq. (14): (min_k Q_k^RL, min_k Q_k^IL) at the deterministic policy action
    tanh(mean(obs)), for obs of shape (B, obs_dim). Pure; call it inside jit. The il value is
    None when the state has no il critics."""
    mean, _ = _policy_dist(config, state.act_dim, state.policy, obs)
    streams = ("rl", "il") if state.has_il else ("rl",)
    q = _stream_min(
        ensemble_apply([state.critic[s] for s in streams], obs, jnp.tanh(mean)), len(streams)
    )
    return q[0], (q[1] if state.has_il else None)
