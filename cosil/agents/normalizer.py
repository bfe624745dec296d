"""Z-score reward normalisers (paper Sec. 3.4, Table 3) as pure functions over explicit state.

Two modes:
- ``running``: mean/variance over every reward ever passed in (never reset), as the authors'
  code did; the batch is folded into the statistics first, then normalised with them.
- ``batch``: each batch is z-scored with its own mean and standard deviation (no state used).
- ``none``: identity (for plain SAC on raw rewards).

The output is ``scale * (z + shift)``. Paper default: scale 1, shift 0 (plain z-score). The
authors' code used scale 10, shift 1 (``10 * (z + 1)``), which keeps rewards mostly positive and
ten times larger relative to the fixed entropy bonus.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import jax.numpy as jnp
from flax import struct

from cosil.ranges import FINITE, POSITIVE, check_fields

NormMode = Literal["running", "batch", "none"]
_MODES = ("running", "batch", "none")


@dataclass(frozen=True)
class NormalizerConfig:
    """How a reward stream is normalised. See module docstring."""

    mode: NormMode = field(
        default="running",
        metadata={"help": "z-score statistics: running (every reward so far), batch, none"},
    )
    scale: float = field(
        default=1.0,
        metadata={"help": "the reward is scale * (z + shift) (authors: 10)", "range": POSITIVE},
    )
    shift: float = field(
        default=0.0,
        metadata={"help": "shift inside the normalised reward (authors: 1)", "range": FINITE},
    )
    eps: float = field(
        default=1e-8,
        metadata={"help": "added to the variance before the sqrt", "range": POSITIVE},
    )

    def __post_init__(self) -> None:
        if self.mode not in _MODES:
            raise ValueError(f"NormalizerConfig.mode={self.mode!r}; allowed: {_MODES}")
        check_fields(self)


@struct.dataclass
class NormalizerState:
    """Running count, mean and sum of squared deviations (Chan et al. parallel update)."""

    count: jnp.ndarray
    mean: jnp.ndarray
    m2: jnp.ndarray

    @property
    def var(self) -> jnp.ndarray:
        return self.m2 / jnp.maximum(self.count, 1.0)


def init_normalizer() -> NormalizerState:
    return NormalizerState(*(jnp.zeros((), jnp.float32) for _ in range(3)))


def update_running(state: NormalizerState, x: jnp.ndarray) -> NormalizerState:
    """Fold a batch into the running statistics (exact, order-independent merge)."""
    x = x.reshape(-1).astype(jnp.float32)
    n_b = jnp.asarray(x.shape[0], jnp.float32)
    mean_b = jnp.mean(x)
    m2_b = jnp.sum((x - mean_b) ** 2)
    n = state.count + n_b
    delta = mean_b - state.mean
    mean = state.mean + delta * n_b / n
    m2 = state.m2 + m2_b + delta**2 * state.count * n_b / n
    return NormalizerState(count=n, mean=mean, m2=m2)


def zscore(x: jnp.ndarray, mean: jnp.ndarray, var: jnp.ndarray, eps: float) -> jnp.ndarray:
    return (x - mean) / jnp.sqrt(var + eps)


def normalize(
    state: NormalizerState, x: jnp.ndarray, cfg: NormalizerConfig
) -> tuple[NormalizerState, jnp.ndarray]:
    """Normalise a reward batch; returns (new_state, scale * (z + shift))."""
    if cfg.mode == "none":
        return state, x
    if cfg.mode == "running":
        state = update_running(state, x)
        z = zscore(x, state.mean, state.var, cfg.eps)
    else:
        z = zscore(x, jnp.mean(x), jnp.var(x), cfg.eps)
    return state, cfg.scale * (z + cfg.shift)
