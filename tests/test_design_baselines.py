"""Random search and CMA-ES: find a sphere's optimum (looser), stay in the box, are seeded."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil.design import CMAES, CMAESConfig, RandomSearch, RandomSearchConfig

TARGET = np.array([0.3, -0.45, 0.6], dtype=np.float32)
LOWER, UPPER = -np.ones(3), np.ones(3)


def make_recording_sphere(target, seen):
    """A sphere objective that also copies every evaluated population to the host."""

    def f(x):
        jax.debug.callback(lambda a: seen.append(np.asarray(a)), x)
        return -jnp.sum((x - jnp.asarray(target)) ** 2, axis=1)

    return f


def test_random_search_finds_sphere_and_respects_bounds():
    seen: list[np.ndarray] = []
    rs = RandomSearch(RandomSearchConfig(n_samples=5000, chunk=1024))  # last chunk is padded
    res = rs.optimise(make_recording_sphere(TARGET, seen), LOWER, UPPER, jax.random.key(0))
    np.testing.assert_allclose(res.best_design, TARGET, atol=0.1)
    assert res.evaluations == 5000
    allx = np.concatenate(seen)
    assert len(seen) == 5  # five chunked objective calls inside one jitted run
    assert np.all(allx >= LOWER) and np.all(allx <= UPPER)
    # The best is the true best of the first n_samples evaluated (padding excluded).
    values = -np.sum((allx[:5000] - TARGET) ** 2, axis=1)
    assert res.best_value == pytest.approx(values.max(), abs=1e-6)
    assert res.history.shape == (5,) and np.all(np.diff(res.history) >= 0)
    again = rs.optimise(make_recording_sphere(TARGET, []), LOWER, UPPER, jax.random.key(0))
    np.testing.assert_array_equal(again.best_design, res.best_design)


def test_cmaes_finds_sphere_respects_bounds_and_is_seeded():
    seen: list[np.ndarray] = []
    es = CMAES(CMAESConfig(population=12, iterations=60, sigma0=0.3))
    res = es.optimise(make_recording_sphere(TARGET, seen), LOWER, UPPER, jax.random.key(1))
    np.testing.assert_allclose(res.best_design, TARGET, atol=1e-2)
    allx = np.concatenate(seen)
    assert all(s.shape == (12, 3) for s in seen)  # one batched call per generation
    assert res.evaluations == len(allx) == 12 * len(res.history)
    assert np.all(allx >= LOWER) and np.all(allx <= UPPER)
    again = es.optimise(make_recording_sphere(TARGET, []), LOWER, UPPER, jax.random.key(1))
    np.testing.assert_array_equal(again.best_design, res.best_design)
    other = es.optimise(make_recording_sphere(TARGET, []), LOWER, UPPER, jax.random.key(2))
    assert not np.array_equal(other.best_design, res.best_design)


def test_cmaes_outside_optimum_reaches_boundary():
    seen: list[np.ndarray] = []
    target = np.array([1.8, -2.5, 0.2], dtype=np.float32)
    es = CMAES(CMAESConfig(population=12, iterations=80))
    res = es.optimise(make_recording_sphere(target, seen), LOWER, UPPER, jax.random.key(3))
    allx = np.concatenate(seen)
    assert np.all(allx >= LOWER) and np.all(allx <= UPPER)
    np.testing.assert_allclose(res.best_design, [1.0, -1.0, 0.2], atol=1e-2)
