"""Factory, config validation (ValueError naming the field) and the design proposer."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil.design import (
    CMAES,
    PSO,
    OptimiserResult,
    PSOConfig,
    RandomSearch,
    make_optimiser,
    propose_design,
    uses_random_design,
)


def test_factory_builds_each_registered_optimiser_with_paper_defaults():
    pso = make_optimiser("pso")
    assert isinstance(pso, PSO)
    assert pso.config == PSOConfig(n_particles=700, iterations=250, c1=0.5, c2=0.3, w=0.9)
    assert isinstance(make_optimiser("random", n_samples=10), RandomSearch)
    assert isinstance(make_optimiser("cmaes", population=8), CMAES)


@pytest.mark.parametrize(
    ("name", "fields", "field", "value"),
    [
        ("pso", {"n_particles": 0}, "n_particles", "0"),
        ("pso", {"iterations": -1}, "iterations", "-1"),
        ("pso", {"c1": float("nan")}, "c1", "nan"),
        ("pso", {"boundary": "reflect"}, "boundary", "reflect"),
        ("pso", {"particles": 10}, "particles", "10"),
        ("random", {"n_samples": 0}, "n_samples", "0"),
        ("cmaes", {"sigma0": 0.0}, "sigma0", "0.0"),
        ("cmaes", {"population": 1}, "population", "1"),
        ("bayesopt", {}, "name", "bayesopt"),
    ],
)
def test_bad_config_raises_value_error_naming_field_and_value(name, fields, field, value):
    with pytest.raises(ValueError) as err:
        make_optimiser(name, **fields)
    assert field in str(err.value) and value in str(err.value)
    if field == "name":
        assert "pso" in str(err.value) and "cmaes" in str(err.value)


def never_called(x):
    raise AssertionError("the objective must not be evaluated")


@pytest.mark.parametrize(
    ("lower", "upper", "field"),
    [
        ([0.0, 1.0], [1.0, 1.0], "lower"),  # lower == upper in dimension 1
        ([0.0, 2.0], [1.0, 1.0], "lower"),
        ([0.0, float("nan")], [1.0, 1.0], "lower"),
        ([0.0, 0.0], [1.0, float("nan")], "upper"),
        ([0.0, 0.0], [1.0, 1.0, 1.0], "lower and upper"),
    ],
)
@pytest.mark.parametrize("name", ["pso", "random", "cmaes"])
def test_bad_bounds_raise_before_any_evaluation(name, lower, upper, field):
    opt = make_optimiser(name)
    with pytest.raises(ValueError, match=field):
        opt.optimise(never_called, np.array(lower), np.array(upper), jax.random.key(0))


def test_proposer_alternates_random_on_odd_iterations_only_when_asked():
    lower, upper = np.array([0.1, 0.2]), np.array([0.3, 0.9])

    class Fixed:
        """A stand-in optimiser that records its calls (no JIT needed)."""

        name = "fixed"
        calls = 0

        def optimise(self, objective, lo, hi, key):
            Fixed.calls += 1
            return OptimiserResult(np.array([0.25, 0.5], np.float32), 1.0, 1, np.ones(1), 0.0)

    opt = Fixed()
    seen = set()
    for i in range(6):
        p = propose_design(
            i, opt, never_called, (lower, upper), jax.random.key(i), alternate_random=True
        )
        if i % 2 == 1:
            assert p.source == "random" and p.result is None
            assert np.all(p.design >= lower) and np.all(p.design <= upper)
            seen.add(tuple(p.design.tolist()))
        else:
            assert p.source == "optimised"
            np.testing.assert_array_equal(p.design, [0.25, 0.5])
    assert Fixed.calls == 3 and len(seen) == 3  # different keys, different random designs
    a = propose_design(1, opt, never_called, (lower, upper), jax.random.key(9), True)
    b = propose_design(1, opt, never_called, (lower, upper), jax.random.key(9), True)
    np.testing.assert_array_equal(a.design, b.design)
    assert all(
        propose_design(i, opt, never_called, (lower, upper), jax.random.key(0)).source
        == "optimised"
        for i in range(4)
    )
    assert [uses_random_design(i, True) for i in range(4)] == [False, True, False, True]
    with pytest.raises(ValueError, match="iteration_index"):
        uses_random_design(-1, True)


def test_proposer_with_real_optimiser_returns_its_result():
    def f(x):
        return -jnp.sum((x - 0.2) ** 2, axis=1)

    p = propose_design(
        0,
        make_optimiser("random", n_samples=500, chunk=500),
        f,
        (np.zeros(2), np.ones(2)),
        jax.random.key(0),
        alternate_random=True,
    )
    assert p.source == "optimised" and p.result is not None
    np.testing.assert_array_equal(p.design, p.result.best_design)
