"""Flax networks for SAC: a squashed-Gaussian policy and a fused critic ensemble.

The critic ensemble stores every member's weights stacked on a leading axis, so the critics of
both reward streams (``rl`` and ``il``, two twins each) run as one batched matmul per layer.
"""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

LOG_2 = 0.6931471805599453


def _xavier(key: jax.Array, shape: tuple[int, ...], dtype=jnp.float32) -> jax.Array:
    """Xavier-uniform over the last two axes (leading axes are ensemble members)."""
    fan_in, fan_out = shape[-2], shape[-1]
    lim = jnp.sqrt(6.0 / (fan_in + fan_out))
    return jax.random.uniform(key, shape, dtype, -lim, lim)


class MLP(nn.Module):
    """ReLU MLP with a linear output layer."""

    hidden_sizes: Sequence[int]
    out_dim: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for h in self.hidden_sizes:
            x = nn.relu(nn.Dense(h, kernel_init=_xavier)(x))
        return nn.Dense(self.out_dim, kernel_init=_xavier)(x)


class GaussianPolicy(nn.Module):
    """pi(a | s, xi): returns (mean, log_std) of the pre-tanh Gaussian; obs has xi appended."""

    hidden_sizes: Sequence[int]
    act_dim: int
    log_std_min: float = -20.0
    log_std_max: float = 2.0

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        out = MLP(self.hidden_sizes, 2 * self.act_dim)(obs)
        mean, log_std = jnp.split(out, 2, axis=-1)
        return mean, jnp.clip(log_std, self.log_std_min, self.log_std_max)


def squashed_sample(
    mean: jax.Array, log_std: jax.Array, key: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Reparameterised tanh-Gaussian sample and its log-probability (summed over actions)."""
    std = jnp.exp(log_std)
    eps = jax.random.normal(key, mean.shape, mean.dtype)
    u = mean + std * eps
    logp_u = -0.5 * eps**2 - log_std - 0.5 * jnp.log(2.0 * jnp.pi)
    # log(1 - tanh(u)^2) written stably as 2 (log 2 - u - softplus(-2u)).
    log_det = 2.0 * (LOG_2 - u - jax.nn.softplus(-2.0 * u))
    return jnp.tanh(u), jnp.sum(logp_u - log_det, axis=-1)


class CriticEnsemble(nn.Module):
    """n independent Q-MLPs on concat(obs, action), weights stacked as (n, in, out).

    Output shape (n, batch). Use :func:`ensemble_apply` on concatenated parameter trees to fuse
    several ensembles (e.g. the rl and il twins) into one call.
    """

    hidden_sizes: Sequence[int]
    n: int = 2

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        x = jnp.concatenate([obs, action], axis=-1)
        sizes = [x.shape[-1], *self.hidden_sizes, 1]
        params = {}
        for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
            params[f"layer_{i}"] = {
                "kernel": self.param(f"kernel_{i}", _xavier, (self.n, a, b)),
                "bias": self.param(f"bias_{i}", nn.initializers.zeros, (self.n, b)),
            }
        return ensemble_forward([params[f"layer_{i}"] for i in range(len(sizes) - 1)], x)


def ensemble_layers(params: dict) -> list[dict]:
    """The CriticEnsemble parameter tree as an ordered list of {kernel, bias} layers."""
    p = params.get("params", params)
    n_layers = sum(1 for k in p if k.startswith("kernel_"))
    return [{"kernel": p[f"kernel_{i}"], "bias": p[f"bias_{i}"]} for i in range(n_layers)]


def ensemble_forward(layers: list[dict], x: jax.Array) -> jax.Array:
    """Batched forward of stacked MLPs. x: (batch, in) shared by all members -> (n, batch)."""
    h = jnp.einsum("bi,nio->nbo", x, layers[0]["kernel"]) + layers[0]["bias"][:, None, :]
    for layer in layers[1:]:
        h = jax.nn.relu(h)
        h = jnp.einsum("nbi,nio->nbo", h, layer["kernel"]) + layer["bias"][:, None, :]
    return h[..., 0]


def ensemble_apply(params_list: Sequence[dict], obs: jax.Array, action: jax.Array) -> jax.Array:
    """Run several CriticEnsemble parameter trees as one fused ensemble -> (sum n_i, batch)."""
    layers = [ensemble_layers(p) for p in params_list]
    fused = [
        jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs, axis=0), *per_layer)
        for per_layer in zip(*layers, strict=True)
    ]
    return ensemble_forward(fused, jnp.concatenate([obs, action], axis=-1))
