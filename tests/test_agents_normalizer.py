"""Z-score reward normalisers: running statistics equal the pooled statistics of all batches."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from cosil.agents.normalizer import NormalizerConfig, init_normalizer, normalize, update_running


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
