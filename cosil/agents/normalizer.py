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
import numpy as np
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
    """Running count, mean and sum of squared deviations (Chan et al. parallel update).

    Kept exact over a whole paper-scale run in float32 arithmetic (JAX's x64 is off): a paper
    run folds in more than 2^32 rewards (16.8 M updates of batch 256), past which a float32
    count stops changing and a float32 mean of 100 no longer moves for a batch at 101. So the
    count is two uint32 words (exact to 2^64) and the mean and M2 are compensated sums: each
    is an unevaluated pair ``hi + lo`` (double-float arithmetic, Knuth's TwoSum), so the tiny
    increments of a late batch accumulate in ``lo`` instead of vanishing.
    """

    count_words: jnp.ndarray  # uint32 (2,): low, high word of the exact count
    mean_parts: jnp.ndarray  # float32 (2,): mean = hi + lo
    m2_parts: jnp.ndarray  # float32 (2,): M2 = hi + lo

    @property
    def count(self) -> jnp.ndarray:
        """The count as float32 (exact below 2^24, correctly rounded above)."""
        lo, hi = self.count_words[0], self.count_words[1]
        return hi.astype(jnp.float32) * jnp.float32(2.0**32) + lo.astype(jnp.float32)

    @property
    def mean(self) -> jnp.ndarray:
        return self.mean_parts[0] + self.mean_parts[1]

    @property
    def var(self) -> jnp.ndarray:
        return (self.m2_parts[0] + self.m2_parts[1]) / jnp.maximum(self.count, 1.0)


def init_normalizer() -> NormalizerState:
    # three buffers of their own: an update donates its state, and one buffer may not be
    # donated twice
    zeros = [jnp.zeros((2,), dtype) for dtype in (jnp.uint32, jnp.float32, jnp.float32)]
    return NormalizerState(*zeros)


def normalizer_state(count: int, mean: float, m2: float) -> NormalizerState:
    """The state holding ``count`` rewards of that mean and M2 (host values, e.g. tests)."""
    count = int(count)
    if not 0 <= count < 2**64:
        raise ValueError(f"count = {count}; must be in [0, 2^64)")

    def parts(v: float) -> jnp.ndarray:
        hi = np.float32(v)
        return jnp.array([hi, np.float32(np.float64(v) - np.float64(hi))], jnp.float32)

    words = jnp.array([count % 2**32, count // 2**32], jnp.uint32)
    return NormalizerState(words, parts(mean), parts(m2))


def _two_sum(a: jnp.ndarray, b: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """``s, e`` with ``s = fl(a + b)`` and ``a + b = s + e`` exactly (Knuth)."""
    s = a + b
    b_virtual = s - a
    return s, (a - (s - b_virtual)) + (b - b_virtual)


def compensated_add(parts: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
    """``hi + lo + x`` as a renormalised pair ``(hi, lo)`` with ``|lo| <= ulp(hi) / 2``."""
    s, e = _two_sum(parts[0], x)
    hi, lo = _two_sum(s, parts[1] + e)
    return jnp.stack([hi, lo])


def _add_count(words: jnp.ndarray, n: int) -> jnp.ndarray:
    """The two-word count plus ``n`` (< 2^32), with the carry into the high word."""
    lo = words[0] + jnp.uint32(n)
    carry = (lo < words[0]).astype(jnp.uint32)
    return jnp.stack([lo, words[1] + carry])


def update_running(state: NormalizerState, x: jnp.ndarray) -> NormalizerState:
    """Fold a batch into the running statistics (exact, order-independent merge)."""
    x = x.reshape(-1).astype(jnp.float32)
    n_b = x.shape[0]
    mean_b = jnp.mean(x)
    m2_b = jnp.sum((x - mean_b) ** 2)
    count_words = _add_count(state.count_words, n_b)
    n_old = state.count
    n = NormalizerState(count_words, state.mean_parts, state.m2_parts).count
    weight = jnp.float32(n_b) / n  # n_b / n: only its relative error (1e-7) matters
    delta = (mean_b - state.mean_parts[0]) - state.mean_parts[1]
    mean_parts = compensated_add(state.mean_parts, delta * weight)
    m2_parts = compensated_add(state.m2_parts, m2_b + delta**2 * n_old * weight)
    return NormalizerState(count_words=count_words, mean_parts=mean_parts, m2_parts=m2_parts)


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
