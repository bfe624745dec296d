"""PSO: finds known optima, respects the box, is deterministic in its key, runs vectorised."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.tree_util import Partial

from cosil.design import PSO, PSOConfig, make_optimiser

TARGET = jnp.array([0.37, -0.61, 0.12])


def neg_sphere(x: jax.Array) -> jax.Array:
    return -jnp.sum((x - TARGET) ** 2, axis=1)


def neg_rosenbrock(x: jax.Array) -> jax.Array:
    """Negated Rosenbrock shifted so its optimum is at (0.6, 0.6**2 - 0.5, ...) - not the centre."""
    z = x + jnp.array([0.4, 0.5, 0.5, 0.5])[: x.shape[1]]
    return -jnp.sum(100.0 * (z[:, 1:] - z[:, :-1] ** 2) ** 2 + (1.0 - z[:, :-1]) ** 2, axis=1)


def test_finds_off_centre_sphere_optimum():
    pso = make_optimiser("pso", n_particles=40, iterations=120)
    res = pso.optimise(neg_sphere, -np.ones(3), np.ones(3), jax.random.key(0))
    np.testing.assert_allclose(res.best_design, np.asarray(TARGET), atol=2e-3)
    assert res.best_value > -1e-5
    assert res.evaluations == 40 * 121
    # history: initial swarm + one entry per iteration, running best, ends at the result.
    assert res.history.shape == (121,)
    assert np.all(np.diff(res.history) >= 0)
    assert res.history[-1] == pytest.approx(res.best_value)
    assert res.history[0] < res.history[-1]
    assert float(neg_sphere(jnp.asarray(res.best_design)[None])[0]) == pytest.approx(
        res.best_value, abs=1e-6
    )


@pytest.mark.parametrize("d", [2, 4])
def test_finds_shifted_rosenbrock_optimum(d):
    # The optimum of z = x + shift is z = 1, i.e. x = 1 - shift: (0.6, 0.5, 0.5, 0.5).
    optimum = 1.0 - np.array([0.4, 0.5, 0.5, 0.5])[:d]
    # Clip bounds: wrapping costs overshooting particles their momentum, and the tolerances
    # below were set for clipping; periodic is checked on the sphere and the bound test.
    pso = PSO(PSOConfig(n_particles=100, iterations=400, boundary="clip"))
    res = pso.optimise(neg_rosenbrock, -np.ones(d), 1.5 * np.ones(d), jax.random.key(1))
    # The curved valley is flat along its floor, so 4-d gets a looser design tolerance.
    np.testing.assert_allclose(res.best_design, optimum, atol=0.01 if d == 2 else 0.05)
    assert res.best_value > -1e-3


@pytest.mark.parametrize("boundary", ["clip", "periodic"])
def test_all_positions_inside_box_and_outside_optimum_lands_on_boundary(boundary):
    lower, upper = np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 1.0])
    target = jnp.array([2.0, -3.0, 0.5])  # outside the box in the first two dimensions

    def f(x):
        return -jnp.sum((x - target) ** 2, axis=1)

    pso = PSO(PSOConfig(n_particles=30, iterations=80, boundary=boundary, record_positions=True))
    res = pso.optimise(f, lower, upper, jax.random.key(2))
    assert res.positions is not None and res.positions.shape == (81, 30, 3)
    assert np.all(res.positions >= lower.astype(np.float32))
    assert np.all(res.positions <= upper.astype(np.float32))
    assert np.all(res.best_design >= lower) and np.all(res.best_design <= upper)
    if boundary == "clip":
        # Clipping makes the boundary optimum exactly reachable.
        assert res.best_design[0] == pytest.approx(1.0, abs=0)
        assert res.best_design[1] == pytest.approx(-1.0, abs=0)
        assert res.best_design[2] == pytest.approx(0.5, abs=1e-3)
    else:
        # Wrapping sends overshooting particles to the far side, so a boundary optimum is only
        # approached from inside: no parameter sits exactly on its bound.
        assert res.history[-1] > res.history[0]
        assert res.best_design[0] < 1.0 and res.best_design[1] > -1.0


def test_same_key_same_result_different_key_different_trajectory():
    pso = PSO(PSOConfig(n_particles=20, iterations=15, record_positions=True))
    a = pso.optimise(neg_sphere, -np.ones(3), np.ones(3), jax.random.key(7))
    b = pso.optimise(neg_sphere, -np.ones(3), np.ones(3), jax.random.key(7))
    c = pso.optimise(neg_sphere, -np.ones(3), np.ones(3), jax.random.key(8))
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.best_design, b.best_design)
    np.testing.assert_array_equal(a.history, b.history)
    assert not np.allclose(a.positions[0], c.positions[0])
    assert not np.allclose(a.positions[-1], c.positions[-1])


def test_one_objective_call_on_whole_swarm_and_no_retrace_for_new_parameters():
    shapes: list[tuple[int, ...]] = []

    def quadratic(centre, x):
        shapes.append(x.shape)  # runs only while tracing
        return -jnp.sum((x - centre) ** 2, axis=1)

    pso = PSO(PSOConfig(n_particles=25, iterations=30))
    r1 = pso.optimise(
        Partial(quadratic, jnp.full(2, 0.2)), -np.ones(2), np.ones(2), jax.random.key(0)
    )
    n_traced = len(shapes)
    # Initial swarm + the scan body: every call sees all particles at once.
    assert shapes == [(25, 2), (25, 2)]
    r2 = pso.optimise(
        Partial(quadratic, jnp.full(2, -0.4)), -np.ones(2), np.ones(2), jax.random.key(0)
    )
    assert len(shapes) == n_traced  # new bound arrays: compiled once, reused
    np.testing.assert_allclose(r1.best_design, [0.2, 0.2], atol=1e-2)
    np.testing.assert_allclose(r2.best_design, [-0.4, -0.4], atol=1e-2)


def test_nan_values_are_never_selected_and_zero_iterations_is_initial_swarm():
    def f(x):
        v = -jnp.sum((x - 0.9) ** 2, axis=1)
        return jnp.where(x[:, 0] > 0.5, jnp.nan, v)  # the true optimum's region is NaN

    res = PSO(PSOConfig(n_particles=30, iterations=40)).optimise(
        f, -np.ones(2), np.ones(2), jax.random.key(3)
    )
    assert np.isfinite(res.best_value) and res.best_design[0] <= 0.5
    res0 = PSO(PSOConfig(n_particles=30, iterations=0)).optimise(
        neg_sphere, -np.ones(3), np.ones(3), jax.random.key(3)
    )
    assert res0.evaluations == 30 and res0.history.shape == (1,)


@pytest.mark.parametrize(
    ("start", "low", "high"), [("box", -20.0, 20.0), ("pyswarms", 0.0, 1.0)]
)  # box: U(-0.1, 0.1) x the width 200; pyswarms (the authors'): U[0, 1) in design units
def test_initial_velocities_follow_velocity_start(start, low, high):
    config = PSOConfig(n_particles=400, iterations=1, w=1.0, c1=0.0, c2=0.0, boundary="clip",
                       velocity_start=start, record_positions=True)  # fmt: skip
    lower, upper = -100.0 * np.ones(2), 100.0 * np.ones(2)
    res = PSO(config).optimise(neg_sphere_2d, lower, upper, jax.random.key(0))
    v = np.asarray(res.positions[1] - res.positions[0])  # one move, no pulls: x1 = x0 + v0
    inside = np.all(np.abs(np.asarray(res.positions[0])) < 79.0, axis=1)  # no bound reached
    v = v[inside]
    assert len(v) > 200 and v.min() >= low - 1e-4 and v.max() <= high + 1e-4
    assert v.min() < low + 0.1 * (high - low) and v.max() > high - 0.1 * (high - low)


def test_an_unknown_velocity_start_is_refused():
    with pytest.raises(ValueError, match="velocity_start must be one of"):
        PSOConfig(velocity_start="zero")


def neg_sphere_2d(x: jax.Array) -> jax.Array:
    return -jnp.sum(x**2, axis=1)
