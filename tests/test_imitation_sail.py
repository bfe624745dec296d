"""SAIL critic: gradient penalty, Wasserstein loss, Eq. (10) reward, learning on two clusters."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil.imitation.sail import (
    SailConfig,
    gradient_penalty,
    imitation_reward,
    init_sail,
    rho,
    sail_reward,
    sail_update,
    sail_update_many,
    transitions,
    wasserstein_critic_loss,
)

F = 2


def test_gradient_penalty_zero_for_unit_norm_gradient():
    x = jax.random.normal(jax.random.PRNGKey(0), (32, 4))
    w = jnp.array([0.6, 0.0, -0.8, 0.0])  # |w| = 1
    assert float(gradient_penalty(lambda v: v @ w, x)) == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(gradient_penalty(lambda v: v @ (2 * w), x), 1.0, rtol=1e-5)
    # rho(v) = |v|_2 has unit gradient everywhere except 0
    assert float(gradient_penalty(lambda v: jnp.linalg.norm(v), x)) == pytest.approx(0, abs=1e-6)
    # quadratic 0.5 |v|^2: gradient v, penalty mean (|v| - 1)^2
    gp = gradient_penalty(lambda v: 0.5 * jnp.sum(v**2), x)
    np.testing.assert_allclose(gp, np.mean((np.linalg.norm(x, axis=1) - 1) ** 2), rtol=1e-4)


def test_wasserstein_loss_hand_computed_without_penalty():
    cfg = SailConfig(hidden_sizes=(8,), gp_lambda=0.0)
    st = init_sail(jax.random.PRNGKey(0), F, cfg)
    agent = jax.random.normal(jax.random.PRNGKey(1), (6, 2 * F))
    expert = jax.random.normal(jax.random.PRNGKey(2), (6, 2 * F)) + 1.0
    loss, m = wasserstein_critic_loss(st.params, agent, expert, jnp.full(6, 0.5), cfg)
    ra, re = rho(st.params, agent, cfg), rho(st.params, expert, cfg)
    np.testing.assert_allclose(loss, np.mean(ra) - np.mean(re), rtol=1e-5)
    cfg10 = SailConfig(hidden_sizes=(8,), gp_lambda=10.0)
    loss10, m10 = wasserstein_critic_loss(st.params, agent, expert, jnp.full(6, 0.5), cfg10)
    np.testing.assert_allclose(loss10, loss + 10.0 * m10["sail_gp"], rtol=1e-5)
    # the fused penalty equals the generic per-row one on the interpolates
    interp = 0.5 * expert + 0.5 * agent
    gp = gradient_penalty(lambda v: rho(st.params, v[None], cfg)[0], interp)
    np.testing.assert_allclose(m10["sail_gp"], gp, rtol=1e-5)
    assert float(m10["sail_gp"]) > 0


def test_imitation_reward_eq10_hand_computed():
    r = imitation_reward(jnp.array([1.0, 2.0]), jnp.array([0.5, 1.5, 4.0]), offset=0.0)
    np.testing.assert_allclose(r, [-1.0, 0.0])
    r1 = imitation_reward(jnp.array([1.0, 2.0]), jnp.array([0.5, 1.5, 4.0]), offset=1.0)
    np.testing.assert_allclose(r1, [0.0, 1.0])


def test_sail_reward_separates_expert_from_random_after_training():
    """Two clusters: expert transitions near +1, agent transitions uniform noise."""
    cfg = SailConfig(hidden_sizes=(64, 64))
    st = init_sail(jax.random.PRNGKey(0), F, cfg)
    rng = np.random.default_rng(0)
    k, n = 100, 64

    def expert(m):
        return (1.0 + 0.1 * rng.normal(size=(*m, 2 * F))).astype(np.float32)

    def random(m):
        return rng.uniform(-2, 2, size=(*m, 2 * F)).astype(np.float32)

    for i in range(3):  # 300 critic updates
        st, m = sail_update_many(st, random((k, n)), expert((k, n)), jax.random.PRNGKey(i), cfg)
    ex, ra, ref = expert((256,)), random((256,)), expert((64,))
    r_ex = sail_reward(st.params, ex[:, :F], ex[:, F:], ref, cfg)
    r_ra = sail_reward(st.params, ra[:, :F], ra[:, F:], ref, cfg)
    assert float(m["sail_w_distance"]) > 0.5
    assert float(jnp.mean(r_ex)) > float(jnp.mean(r_ra)) + 0.5
    assert abs(float(jnp.mean(r_ex))) < 0.2  # Eq. (10) centres expert-like rewards at 0
    assert int(st.step) == 300


def test_sail_update_deterministic_and_reward_batched():
    cfg = SailConfig(hidden_sizes=(16,))
    x = jax.random.normal(jax.random.PRNGKey(1), (8, 2 * F))
    e = x + 1.0
    s1, _ = sail_update(init_sail(jax.random.PRNGKey(0), F, cfg), x, e, jax.random.PRNGKey(2), cfg)
    s2, _ = sail_update(init_sail(jax.random.PRNGKey(0), F, cfg), x, e, jax.random.PRNGKey(2), cfg)
    for a, b in zip(jax.tree_util.tree_leaves(s1), jax.tree_util.tree_leaves(s2), strict=True):
        np.testing.assert_array_equal(a, b)
    r = sail_reward(s1.params, x[:, :F], x[:, F:], e, cfg)
    single = [
        sail_reward(s1.params, x[i : i + 1, :F], x[i : i + 1, F:], e, cfg)[0] for i in range(8)
    ]
    np.testing.assert_allclose(r, single, rtol=1e-5)
    np.testing.assert_array_equal(transitions(x[:, :F], x[:, F:]), x)


def test_defaults_and_validation():
    c = SailConfig()
    assert (c.hidden_sizes, c.lr, c.betas, c.weight_decay, c.batch_size, c.gp_lambda) == (
        (256, 256),
        3e-4,
        (0.5, 0.9),
        1e-5,
        64,
        10.0,
    )
    assert not c.use_prior
    with pytest.raises(ValueError, match="gp_lambda"):
        SailConfig(gp_lambda=-1.0)
    with pytest.raises(ValueError, match="act_dim"):
        init_sail(jax.random.PRNGKey(0), F, SailConfig(use_prior=True))


def test_airl_reward_eq9_and_discriminator_loss_hand_computed():
    from cosil.imitation.sail import airl_discriminator_loss, airl_reward

    d = np.array([0.2, 0.5, 0.9])
    logit = np.log(d / (1 - d))
    np.testing.assert_allclose(
        airl_reward(jnp.asarray(logit)), np.log(d) - np.log(1 - d), rtol=1e-5, atol=1e-6
    )
    # D(agent) = 0.2, D(expert) = 0.9: -log 0.9 - log 0.8
    loss = airl_discriminator_loss(jnp.asarray(logit[:1]), jnp.asarray(logit[2:]))
    np.testing.assert_allclose(loss, -np.log(0.9) - np.log(0.8), rtol=1e-5)
