"""Z-score reward normalisers: running statistics equal the pooled statistics of all batches."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from cosil.agents.normalizer import (
    NormalizerConfig,
    init_normalizer,
    normalize,
    normalizer_state,
    update_running,
)


def test_running_stats_equal_pooled_stats():
    rng = np.random.default_rng(0)
    batches = [rng.normal(3.0, 2.0, size=n).astype(np.float32) for n in (5, 17, 64, 1)]
    s = init_normalizer()
    for b in batches:
        s = update_running(s, jnp.asarray(b))
    pooled = np.concatenate(batches)
    assert float(s.count) == len(pooled)
    np.testing.assert_allclose(s.mean, pooled.mean(), rtol=1e-5)
    np.testing.assert_allclose(s.var, pooled.var(), rtol=1e-4)


def test_running_normalise_uses_stats_including_the_batch():
    cfg = NormalizerConfig(mode="running")
    s, y = normalize(init_normalizer(), jnp.array([1.0, 3.0]), cfg)
    np.testing.assert_allclose(y, [-1.0, 1.0], rtol=1e-5)  # mean 2, std 1
    s, y = normalize(s, jnp.array([5.0, 7.0]), cfg)  # pooled mean 4, var 5
    np.testing.assert_allclose(y, (np.array([5.0, 7.0]) - 4.0) / np.sqrt(5.0), rtol=1e-5)


def test_batch_mode_scale_shift_and_none():
    x = jnp.array([0.0, 2.0, 4.0])
    s0 = init_normalizer()
    s, y = normalize(s0, x, NormalizerConfig(mode="batch", scale=10.0, shift=1.0))
    z = (np.array([0.0, 2.0, 4.0]) - 2.0) / np.sqrt(8.0 / 3.0)
    np.testing.assert_allclose(y, 10.0 * (z + 1.0), rtol=1e-5)  # the authors' 10 (z + 1)
    assert float(s.count) == 0.0  # the per-batch variant keeps no state
    _, y = normalize(s0, x, NormalizerConfig(mode="none"))
    np.testing.assert_array_equal(y, x)
    # a constant offset on the input cancels under z-scoring (e.g. SAIL's +1)
    _, y1 = normalize(s0, x + 1.0, NormalizerConfig(mode="running"))
    _, y0 = normalize(s0, x, NormalizerConfig(mode="running"))
    np.testing.assert_allclose(y1, y0, atol=1e-6)


def test_bad_mode_raises():
    with pytest.raises(ValueError, match="mode"):
        NormalizerConfig(mode="minmax")


def _state_at(count: int, mean: float, var: float):
    """A running state as if ``count`` rewards of that mean and variance had been folded in."""
    return normalizer_state(count, mean, var * count)


def test_running_stats_stay_exact_past_two_to_the_32_rewards():
    """Paper runs fold in > 2^32 rewards (16.8 M updates of batch 256): the count must keep
    counting and a mean of 100 must still move for batches at 101 (in float32 both freeze)."""
    import jax

    n0, batches, b = 2**33 + 12345, 2000, 256
    s = _state_at(n0, 100.0, 4.0)
    x = jnp.full((b,), 101.0, jnp.float32)
    fold = jax.jit(lambda s: jax.lax.fori_loop(0, batches, lambda _, t: update_running(t, x), s))
    s = fold(s)
    n = n0 + batches * b
    assert int(s.count_words[0]) + 2**32 * int(s.count_words[1]) == n  # exact integer count
    # float64 reference: pooled mean and variance of the two groups
    mean = (100.0 * n0 + 101.0 * batches * b) / n
    var = (4.0 * n0 + (100.0 - mean) ** 2 * n0 + (101.0 - mean) ** 2 * batches * b) / n
    got_mean = float(np.float64(s.mean_parts[0]) + np.float64(s.mean_parts[1]))
    got_m2 = float(np.float64(s.m2_parts[0]) + np.float64(s.m2_parts[1]))
    assert abs((got_mean - 100.0) - (mean - 100.0)) < 1e-3 * (mean - 100.0)  # the shift, 0.1%
    np.testing.assert_allclose(got_m2 / n, var, rtol=1e-6)
    # the naive float32 update loses the whole shift: this is what the pairs are for
    naive = np.float32(100.0) + np.float32(1.0) * np.float32(b) / np.float32(n)
    assert naive == np.float32(100.0)


def test_count_carries_into_the_high_word():
    s = _state_at(2**32 - 100, 0.0, 1.0)
    s = update_running(s, jnp.zeros((256,), jnp.float32))
    assert [int(w) for w in s.count_words] == [156, 1]
    assert float(s.count) == np.float32(2**32 + 156)
