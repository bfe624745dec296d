"""The Eq. (14) surrogate objective, and the optimiser on it versus random designs."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.tree_util import Partial

from cosil.design import PSO, PSOConfig, design_objective, replace_design

STATE, DESIGN = 3, 2  # observation = 3 state entries, then the 2-entry design at the end
TARGET = np.array([0.4, -0.2])
START = np.array(
    [[0.1, 0.2, 0.3, 9.0, 9.0], [1.0, -1.0, 0.5, -7.0, 3.0], [0.0, 2.0, 0.0, 5.0, 5.0]]
)
DESIGNS = np.array([[0.4, -0.2], [0.0, 0.0], [1.0, 0.5], [-0.3, 0.7]])


def q_rl_np(obs):
    return -np.sum((obs[:, STATE:] - TARGET) ** 2, axis=1) + obs[:, :STATE].sum(axis=1)


def q_il_np(obs):
    return obs[:, 0] * obs[:, -1] - 2.0 * obs[:, 1]


def q_both(obs):
    rl = -jnp.sum((obs[:, STATE:] - TARGET) ** 2, axis=1) + obs[:, :STATE].sum(axis=1)
    return rl, obs[:, 0] * obs[:, -1] - 2.0 * obs[:, 1]


def expected(omega):
    """Hand loop: for each design, swap it into each start state, then average Eq. (14)."""
    out = []
    for xi in DESIGNS:
        obs = START.copy()
        obs[:, STATE:] = xi
        out.append(np.mean((1 - omega) * q_rl_np(obs) + omega * q_il_np(obs)))
    return np.array(out)


@pytest.mark.parametrize("omega", [0.0, 0.5, 1.0])
def test_objective_is_mean_over_start_states_of_weighted_critics(omega):
    f = design_objective(q_both, START, slice(STATE, None), omega)
    np.testing.assert_allclose(np.asarray(f(jnp.asarray(DESIGNS))), expected(omega), rtol=1e-5)


def test_only_design_slice_is_replaced_and_slice_forms_agree():
    obs = np.asarray(replace_design(jnp.asarray(START), jnp.asarray(DESIGNS), STATE, STATE + 2))
    assert obs.shape == (4, 3, 5)
    for i in range(4):
        np.testing.assert_array_equal(obs[i, :, :STATE], START[:, :STATE].astype(np.float32))
        np.testing.assert_array_equal(
            obs[i, :, STATE:], np.broadcast_to(DESIGNS[i], (3, 2)).astype(np.float32)
        )
    forms = [slice(3, 5), slice(-2, None), (3, 5), (-2, 5)]
    values = [
        np.asarray(design_objective(q_both, START, s, 0.5)(jnp.asarray(DESIGNS))) for s in forms
    ]
    for v in values[1:]:
        np.testing.assert_array_equal(v, values[0])


def test_omega_zero_never_uses_il_and_omega_one_never_uses_rl():
    def q_rl_only(obs):
        return q_both(obs)[0], None

    f0 = design_objective(q_rl_only, START, slice(STATE, None), 0.0)
    np.testing.assert_allclose(np.asarray(f0(jnp.asarray(DESIGNS))), expected(0.0), rtol=1e-5)

    def q_nan_il(obs):
        return q_both(obs)[0], jnp.full(obs.shape[0], jnp.nan)

    f0n = design_objective(q_nan_il, START, slice(STATE, None), 0.0)
    assert np.all(np.isfinite(np.asarray(f0n(jnp.asarray(DESIGNS)))))

    def q_inf_rl(obs):
        return jnp.full(obs.shape[0], jnp.inf), q_both(obs)[1]

    f1 = design_objective(q_inf_rl, START, slice(STATE, None), 1.0)
    np.testing.assert_allclose(np.asarray(f1(jnp.asarray(DESIGNS))), expected(1.0), rtol=1e-5)
    with pytest.raises(ValueError, match="min_q_il"):
        design_objective(q_rl_only, START, slice(STATE, None), 0.5)(jnp.asarray(DESIGNS))


def test_q_fn_called_once_on_all_particles_times_states_and_chunking_matches():
    shapes: list[tuple[int, ...]] = []

    def q_logged(obs):
        shapes.append(obs.shape)
        return q_both(obs)

    f = design_objective(q_logged, START, slice(STATE, None), 0.5)
    full = np.asarray(f(jnp.asarray(DESIGNS)))
    assert shapes == [(4 * 3, 5)]
    chunked = design_objective(q_both, START, slice(STATE, None), 0.5, chunk=3)  # 4 = 3 + 1 pad
    np.testing.assert_allclose(np.asarray(jax.jit(chunked)(jnp.asarray(DESIGNS))), full, rtol=1e-6)


def test_bad_surrogate_inputs_raise():
    with pytest.raises(ValueError, match="omega_opt"):
        design_objective(q_both, START, slice(STATE, None), 1.5)
    with pytest.raises(ValueError, match="design_slice"):
        design_objective(q_both, START, slice(5, 5), 0.0)
    with pytest.raises(ValueError, match="design_slice"):
        design_objective(q_both, START, slice(3, 5, 2), 0.0)
    with pytest.raises(ValueError, match="start_obs"):
        design_objective(q_both, START[0], slice(3, 5), 0.0)
    with pytest.raises(ValueError, match="chunk"):
        design_objective(q_both, START, slice(3, 5), 0.0, chunk=0)
    with pytest.raises(ValueError, match="designs must have shape"):
        design_objective(q_both, START, slice(3, 5), 0.0)(jnp.ones((4, 3)))


def mlp_q(params, obs):
    """A small smooth critic-like surrogate: tanh MLP on the observation, IL = another head."""
    h = jnp.tanh(obs @ params["w1"] + params["b1"])
    h = jnp.tanh(h @ params["w2"] + params["b2"])
    out = h @ params["w3"]
    return out[:, 0], out[:, 1]


def test_optimised_design_beats_best_of_1000_random_designs():
    gen = np.random.default_rng(42)
    obs_dim, d = 8, 3
    params = {
        "w1": gen.normal(size=(obs_dim, 32)) / np.sqrt(obs_dim) * 2.0,
        "b1": gen.normal(size=32) * 0.5,
        "w2": gen.normal(size=(32, 32)) / np.sqrt(32),
        "b2": np.zeros(32),
        "w3": gen.normal(size=(32, 2)),
    }
    params = {k: jnp.asarray(v, dtype=jnp.float32) for k, v in params.items()}
    start = gen.normal(size=(16, obs_dim))
    lower, upper = np.array([0.5, -1.0, 0.0]), np.array([2.0, 1.0, 0.3])
    f = design_objective(Partial(mlp_q, params), start, slice(obs_dim - d, None), 0.3)
    res = PSO(PSOConfig(n_particles=64, iterations=60)).optimise(f, lower, upper, jax.random.key(0))
    rand = np.random.default_rng(0).uniform(lower, upper, size=(1000, d)).astype(np.float32)
    best_random = float(np.max(np.asarray(jax.jit(f)(jnp.asarray(rand)))))
    at_best = float(jax.jit(f)(jnp.asarray(res.best_design)[None])[0])
    assert at_best == pytest.approx(res.best_value, abs=1e-5)
    assert np.all(res.best_design >= lower.astype(np.float32))
    assert np.all(res.best_design <= upper.astype(np.float32))
    assert res.best_value >= best_random - 1e-6
