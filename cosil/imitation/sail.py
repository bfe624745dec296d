"""SAIL: a Wasserstein critic rho over feature transitions and the imitation reward (Eq. 10).

rho takes the transition x = concat(phi(s), phi(s')) (as the authors' code did; Eq. 10 prints
rho(phi(s_t+1)) alone). It is trained as a WGAN-GP critic (Gulrajani et al. 2017): it maximises
mean rho(expert) - mean rho(agent) with a gradient penalty lambda (|grad| - 1)^2 on random
interpolates; no weight clipping. Defaults follow Table 3 (hidden 256, lr 3e-4, weight decay
1e-5, batch 64) plus the authors' Adam betas (0.5, 0.9) and lambda 10.

Optional policy prior (off by default: the paper's method section does not use it; Table 3 only
lists its weight decay): an inverse-dynamics net g(phi, phi', xi) -> action trained by MSE on
agent transitions, and a forward net f(phi) -> phi' trained by MSE on expert transitions (the
authors used a small VAE here; a deterministic MLP is our simplification). The prior action
g(phi, f(phi), xi) is what the expert would do from this state; SAC adds
``prior_weight * |tanh(mean) - prior|^2`` to its policy loss.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import jax
import jax.numpy as jnp
import optax
from flax import struct

from cosil.agents.networks import MLP
from cosil.agents.transfer import device_copies
from cosil.ranges import AT_LEAST_0, AT_LEAST_1, FINITE, LAYERS, POSITIVE, Range, check_fields

Params = dict


@dataclass(frozen=True)
class SailConfig:
    """SAIL hyper-parameters (Table 3 and ``docs/authors-code.md``); each field's meaning is its
    ``help`` metadata. ``reward_offset`` cancels exactly under z-score normalisation (running
    or batch), so it matters only with ``NormalizerConfig(mode="none")``."""

    hidden_sizes: tuple[int, ...] = field(
        default=(256, 256),
        metadata={
            "help": "hidden layers of the critic rho (Table 3: 256; authors: 200 200)",
            "range": LAYERS,
        },
    )
    lr: float = field(
        default=3e-4, metadata={"help": "Adam learning rate of the critic", "range": POSITIVE}
    )
    betas: tuple[float, float] = field(
        default=(0.5, 0.9),
        metadata={
            "help": "Adam betas of the critic",
            "range": Range(
                0, 1, high_open=True, items=True, length=2, text="two numbers in [0, 1)"
            ),
        },
    )
    weight_decay: float = field(
        default=1e-5,
        metadata={"help": "critic L2 weight decay (torch-style coupled)", "range": AT_LEAST_0},
    )
    batch_size: int = field(
        default=64,
        metadata={
            "help": "agent and expert transitions per critic update (Table 3)",
            "range": AT_LEAST_1,
        },
    )
    gp_lambda: float = field(
        default=10.0, metadata={"help": "WGAN-GP gradient-penalty weight", "range": AT_LEAST_0}
    )
    reward_offset: float = field(
        default=0.0,
        metadata={"help": "constant added to Eq. 10 (paper: 0; authors: 1)", "range": FINITE},
    )
    pretrain_updates: int = field(
        default=10_000,
        metadata={
            "help": "offline critic updates after each design change (Table 3)",
            "range": AT_LEAST_0,
        },
    )
    use_prior: bool = field(
        default=False, metadata={"help": "train the authors' inverse-dynamics policy prior"}
    )
    design_dim: int = field(
        default=0,
        metadata={
            "help": "trailing observation entries that are the design xi (the prior's input)",
            "range": AT_LEAST_0,
            "derived": True,  # from the environment
        },
    )
    prior_hidden_sizes: tuple[int, ...] = field(
        default=(256, 256),
        metadata={
            "help": "hidden layers of the prior's inverse-dynamics and forward nets",
            "range": LAYERS,
        },
    )

    def __post_init__(self) -> None:
        check_fields(self)
        object.__setattr__(self, "hidden_sizes", tuple(self.hidden_sizes))
        object.__setattr__(self, "prior_hidden_sizes", tuple(self.prior_hidden_sizes))
        object.__setattr__(self, "betas", tuple(self.betas))


@struct.dataclass
class PriorState:
    inv: Params
    inv_opt: optax.OptState
    fwd: Params
    fwd_opt: optax.OptState


@struct.dataclass
class SailState:
    params: Params
    opt_state: optax.OptState
    rng: jax.Array
    step: jax.Array
    prior: PriorState | None = None


def _rho_net(cfg: SailConfig) -> MLP:
    return MLP(cfg.hidden_sizes, 1)


def _tx(cfg: SailConfig) -> optax.GradientTransformation:
    parts = [optax.add_decayed_weights(cfg.weight_decay)] if cfg.weight_decay > 0 else []
    return optax.chain(*parts, optax.adam(cfg.lr, b1=cfg.betas[0], b2=cfg.betas[1]))


def _prior_tx(cfg: SailConfig) -> optax.GradientTransformation:
    parts = [optax.add_decayed_weights(cfg.weight_decay)] if cfg.weight_decay > 0 else []
    return optax.chain(*parts, optax.adam(cfg.lr))


def transitions(feat: jax.Array, next_feat: jax.Array) -> jax.Array:
    """The critic's input: concat(phi(s), phi(s')) on the last axis."""
    return jnp.concatenate([feat, next_feat], axis=-1)


def init_sail(
    key: jax.Array, feat_dim: int, config: SailConfig, act_dim: int | None = None
) -> SailState:
    """Initialise rho (and the prior nets when ``config.use_prior``; then act_dim is needed)."""
    if feat_dim <= 0:
        raise ValueError(f"feat_dim={feat_dim}; must be > 0")
    if config.use_prior and not act_dim:
        raise ValueError("init_sail: act_dim must be given when SailConfig.use_prior")
    state = _build_sail(key, feat_dim, config, act_dim)
    return device_copies(state)


@partial(jax.jit, static_argnames=("feat_dim", "config", "act_dim"))
def _build_sail(key: jax.Array, feat_dim: int, config: SailConfig, act_dim: int | None):
    # One compiled initialiser instead of one eager compile per layer shape.
    k_rho, k_inv, k_fwd, k_rng = jax.random.split(key, 4)
    params = _rho_net(config).init(k_rho, jnp.zeros((1, 2 * feat_dim)))
    prior = None
    if config.use_prior:
        inv = MLP(config.prior_hidden_sizes, act_dim).init(
            k_inv, jnp.zeros((1, 2 * feat_dim + config.design_dim))
        )
        fwd = MLP(config.prior_hidden_sizes, feat_dim).init(k_fwd, jnp.zeros((1, feat_dim)))
        prior = PriorState(inv, _prior_tx(config).init(inv), fwd, _prior_tx(config).init(fwd))
    return SailState(params, _tx(config).init(params), k_rng, jnp.zeros((), jnp.int32), prior)


def rho(params: Params, x: jax.Array, config: SailConfig) -> jax.Array:
    """Kantorovich potential rho(phi, phi') for transitions x of shape (B, 2F) -> (B,)."""
    return _rho_net(config).apply(params, x)[..., 0]


def gradient_penalty(fn: Callable[[jax.Array], jax.Array], x: jax.Array) -> jax.Array:
    """WGAN-GP term mean_i (|grad_x fn(x_i)|_2 - 1)^2 for a scalar function of one row."""
    grads = jax.vmap(jax.grad(fn))(x)
    norms = jnp.sqrt(jnp.sum(grads**2, axis=-1) + 1e-12)
    return jnp.mean((norms - 1.0) ** 2)


def wasserstein_critic_loss(
    params: Params, agent: jax.Array, expert: jax.Array, eps: jax.Array, config: SailConfig
) -> tuple[jax.Array, dict]:
    """mean rho(agent) - mean rho(expert) + lambda GP on eps * expert + (1 - eps) * agent.

    (A single fused rho pass over [agent; expert; interpolates] was measured slower on CPU.)
    """
    r_agent, r_expert = rho(params, agent, config), rho(params, expert, config)
    interp = eps[:, None] * expert + (1.0 - eps[:, None]) * agent
    gp = gradient_penalty(lambda v: rho(params, v[None], config)[0], interp)
    w_dist = jnp.mean(r_expert) - jnp.mean(r_agent)
    return -w_dist + config.gp_lambda * gp, {"sail_w_distance": w_dist, "sail_gp": gp}


def sail_step(
    state: SailState, agent: jax.Array, expert: jax.Array, key: jax.Array, config: SailConfig
) -> tuple[SailState, dict]:
    n = min(agent.shape[0], expert.shape[0])
    agent, expert = agent[:n], expert[:n]
    eps = jax.random.uniform(key, (n,))
    (loss, metrics), grads = jax.value_and_grad(wasserstein_critic_loss, has_aux=True)(
        state.params, agent, expert, eps, config
    )
    upd, opt_state = _tx(config).update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, upd)
    metrics["sail_loss"] = loss
    return state.replace(params=params, opt_state=opt_state, step=state.step + 1), metrics


@partial(jax.jit, static_argnames="config")
def sail_update(
    state: SailState,
    agent_trans: jax.Array,
    expert_trans: jax.Array,
    key: jax.Array,
    config: SailConfig,
) -> tuple[SailState, dict]:
    """One critic update on agent and expert transitions of shape (B, 2F)."""
    return sail_step(state, agent_trans, expert_trans, key, config)


@partial(jax.jit, static_argnames="config")
def sail_update_many(
    state: SailState,
    agent_trans: jax.Array,
    expert_trans: jax.Array,
    key: jax.Array,
    config: SailConfig,
) -> tuple[SailState, dict]:
    """K critic updates in one call (e.g. the 10^4 offline pre-training updates, in chunks);
    inputs have a leading K axis. Returns the last update's metrics."""
    keys = jax.random.split(key, agent_trans.shape[0])

    def body(s, xs):
        return sail_step(s, xs[0], xs[1], xs[2], config)

    state, metrics = jax.lax.scan(body, state, (agent_trans, expert_trans, keys))
    return state, jax.tree_util.tree_map(lambda m: m[-1], metrics)


def imitation_reward(rho_agent: jax.Array, rho_expert: jax.Array, offset: float) -> jax.Array:
    """Eq. (10): rho(phi(s), phi(s')) - E_expert[rho] (+ offset; see SailConfig)."""
    return rho_agent - jnp.mean(rho_expert) + offset


def sail_reward(
    params: Params,
    feat: jax.Array,
    next_feat: jax.Array,
    expert_trans: jax.Array,
    config: SailConfig,
) -> jax.Array:
    """Batched imitation reward for agent transitions (B, F), (B, F) -> (B,). Pure."""
    x = transitions(feat, next_feat)
    r_all = rho(params, jnp.concatenate([x, expert_trans], axis=0), config)
    b = feat.shape[0]
    return imitation_reward(r_all[:b], r_all[b:], config.reward_offset)


# ---------------------------------------------------------------- inverse-dynamics prior


def prior_action(
    prior: PriorState, feat: jax.Array, design: jax.Array, config: SailConfig, act_dim: int
) -> jax.Array:
    """Action the expert would take: g(phi, f(phi), xi), squashed to [-1, 1]."""
    fwd_net = MLP(config.prior_hidden_sizes, feat.shape[-1])
    inv_net = MLP(config.prior_hidden_sizes, act_dim)
    nxt = fwd_net.apply(prior.fwd, feat)
    return jnp.tanh(inv_net.apply(prior.inv, jnp.concatenate([feat, nxt, design], axis=-1)))


def prior_step(
    prior: PriorState, feat, next_feat, design, action, exp_feat, exp_next, config: SailConfig
) -> tuple[PriorState, dict]:
    act_dim = action.shape[-1]
    inv_net = MLP(config.prior_hidden_sizes, act_dim)
    fwd_net = MLP(config.prior_hidden_sizes, feat.shape[-1])

    def inv_loss(p):
        pred = jnp.tanh(inv_net.apply(p, jnp.concatenate([feat, next_feat, design], axis=-1)))
        return jnp.mean(jnp.sum((pred - action) ** 2, -1))

    def fwd_loss(p):
        return jnp.mean(jnp.sum((fwd_net.apply(p, exp_feat) - exp_next) ** 2, -1))

    tx = _prior_tx(config)
    li, gi = jax.value_and_grad(inv_loss)(prior.inv)
    lf, gf = jax.value_and_grad(fwd_loss)(prior.fwd)
    ui, inv_opt = tx.update(gi, prior.inv_opt, prior.inv)
    uf, fwd_opt = tx.update(gf, prior.fwd_opt, prior.fwd)
    new = PriorState(
        optax.apply_updates(prior.inv, ui), inv_opt, optax.apply_updates(prior.fwd, uf), fwd_opt
    )
    return new, {"prior_inv_loss": li, "prior_fwd_loss": lf}


# ---------------------------------------------------------------- AIRL-style alternative


def airl_reward(logit: jax.Array) -> jax.Array:
    """Eq. (9): log D - log(1 - D) with D = sigmoid(logit), which is the logit itself
    (computed from the logit for numerical stability)."""
    return jax.nn.log_sigmoid(logit) - jax.nn.log_sigmoid(-logit)


def airl_discriminator_loss(logit_agent: jax.Array, logit_expert: jax.Array) -> jax.Array:
    """Binary cross-entropy for D (expert = 1, agent = 0), the alternative to the WGAN critic;
    train an ``MLP(hidden, 1)`` on feature transitions with it and reward with airl_reward."""
    return -jnp.mean(jax.nn.log_sigmoid(logit_expert)) - jnp.mean(jax.nn.log_sigmoid(-logit_agent))
