"""SAC with reward-specific critics: hand-computed losses, stream isolation, targets."""

from __future__ import annotations

import flax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil.agents.losses import alpha_loss, critic_td_loss, policy_loss, soft_td_target
from cosil.agents.networks import CriticEnsemble, GaussianPolicy, ensemble_apply, squashed_sample
from cosil.agents.normalizer import NormalizerConfig
from cosil.agents.sac import (
    SACConfig,
    _critic_tx,
    act,
    init_sac,
    policy_mean_q,
    sac_update,
    sac_update_many,
)

OBS, ACT, B = 5, 2, 16
SMALL = dict(hidden_sizes=(32, 32))
# One shared config, so most tests reuse one compiled update.
CFG = SACConfig(rl_norm=NormalizerConfig(mode="none"), **SMALL)


def make_batch(seed: int, n: int = B, il: bool = False, k: int | None = None) -> dict:
    rng = np.random.default_rng(seed)
    lead = (n,) if k is None else (k, n)
    b = {
        "obs": rng.normal(size=(*lead, OBS)).astype(np.float32),
        "action": rng.uniform(-1, 1, size=(*lead, ACT)).astype(np.float32),
        "reward": rng.normal(size=lead).astype(np.float32),
        "next_obs": rng.normal(size=(*lead, OBS)).astype(np.float32),
        "done": (rng.uniform(size=lead) < 0.2).astype(np.float32),
    }
    if il:
        b["il_reward"] = rng.normal(size=lead).astype(np.float32)
    return b


def leaves_equal(a, b) -> bool:
    return all(
        np.array_equal(x, y)
        for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True)
    )


def copy(tree):
    return jax.tree_util.tree_map(lambda x: np.array(x), tree)


def test_soft_td_target_and_critic_loss_hand_computed():
    r = jnp.array([1.0, -2.0])
    done = jnp.array([0.0, 1.0])
    next_q_min = jnp.array([3.0, 5.0])
    next_logp = jnp.array([-1.0, 0.5])
    y = soft_td_target(r, done, next_q_min, next_logp, gamma=0.9, alpha=jnp.asarray(0.5))
    # 1 + 0.9 * (3 + 0.5) = 4.15 ; terminal row keeps only the reward
    np.testing.assert_allclose(y, [4.15, -2.0], rtol=1e-6)
    q = jnp.array([[4.0, -1.0], [5.15, -2.0]])  # twins x batch
    # 0.5 * mean_b [ (4-4.15)^2 + 1^2 , (-1+2)^2 + 0 ] = 0.5 * mean([0.0225 + 1, 1]) = 0.50563
    np.testing.assert_allclose(critic_td_loss(q, y), 0.5 * (1.0225 + 1.0) / 2, rtol=1e-6)


def test_policy_loss_eq13_hand_computed():
    q_rl, q_il = jnp.array([2.0, 4.0]), jnp.array([10.0, 0.0])
    logp = jnp.array([-1.0, 1.0])
    alpha = jnp.asarray(0.2)
    # omega 0.25: mean(0.2 logp - (0.75 q_rl + 0.25 q_il)) = mean([-0.2-4, 0.2-3]) = -3.5
    np.testing.assert_allclose(policy_loss(q_rl, q_il, logp, 0.25, alpha), -3.5, rtol=1e-6)
    np.testing.assert_allclose(policy_loss(q_rl, None, logp, 0.0, alpha), -3.0, rtol=1e-6)
    # omega = 1 is pure imitation: the rl critics have no say
    np.testing.assert_allclose(policy_loss(q_rl * 100, q_il, logp, 1.0, alpha), -5.0, rtol=1e-6)
    g = jax.grad(lambda q: policy_loss(q, q_il, logp, 1.0, alpha))(q_rl)
    np.testing.assert_array_equal(g, 0.0)


def test_alpha_loss_hand_computed():
    logp = jnp.array([-1.0, -3.0])
    # -log_alpha * mean(logp + H) with H = -2  -> -0.5 * mean([-3, -5]) = 2
    np.testing.assert_allclose(alpha_loss(jnp.asarray(0.5), logp, -2.0), 2.0, rtol=1e-6)


def test_squashed_sample_logprob_matches_change_of_variables():
    mean = jnp.array([[0.3, -1.2]])
    log_std = jnp.array([[-0.5, 0.1]])
    key = jax.random.PRNGKey(3)
    a, logp = squashed_sample(mean, log_std, key)
    eps = jax.random.normal(key, mean.shape)
    u = np.asarray(mean + jnp.exp(log_std) * eps, np.float64)
    std = np.exp(np.asarray(log_std, np.float64))
    gauss = -0.5 * ((u - np.asarray(mean)) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)
    expected = np.sum(gauss - np.log(1 - np.tanh(u) ** 2), axis=-1)
    np.testing.assert_allclose(a, np.tanh(u), rtol=1e-5)
    np.testing.assert_allclose(logp, expected, rtol=1e-4)


def test_fused_ensemble_equals_separate_ensembles():
    net = CriticEnsemble((8, 8), n=2)
    o, a = jnp.ones((3, OBS)), jnp.full((3, ACT), 0.5)
    p1 = net.init(jax.random.PRNGKey(0), o, a)
    p2 = net.init(jax.random.PRNGKey(1), o, a)
    fused = ensemble_apply([p1, p2], o, a)
    assert fused.shape == (4, 3)
    np.testing.assert_allclose(fused[:2], net.apply(p1, o, a), rtol=1e-6)
    np.testing.assert_allclose(fused[2:], net.apply(p2, o, a), rtol=1e-6)
    assert not np.allclose(fused[:2], fused[2:])


def test_update_critic_loss_matches_manual_recomputation():
    cfg = CFG
    state = init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg)
    before = copy(state)
    batch = make_batch(1)
    _, m = sac_update(state, batch, cfg)
    # recompute the loss with the same sub-keys the update uses
    _, k_next, _ = jax.random.split(before.rng, 3)
    pol = GaussianPolicy(cfg.hidden_sizes, ACT)
    mean, log_std = pol.apply(before.policy, batch["next_obs"])
    na, nlogp = squashed_sample(mean, log_std, k_next)
    net = CriticEnsemble(cfg.hidden_sizes)
    qn = np.asarray(net.apply(before.target["rl"], batch["next_obs"], na)).min(0)
    y = batch["reward"] + 0.99 * (1 - batch["done"]) * (qn - 0.2 * np.asarray(nlogp))
    q = np.asarray(net.apply(before.critic["rl"], batch["obs"], batch["action"]))
    expected = np.mean(np.sum(0.5 * (q - y) ** 2, axis=0))
    np.testing.assert_allclose(m["critic_loss_rl"], expected, rtol=1e-5)


def test_target_networks_move_by_tau():
    cfg = CFG
    state = init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg)
    # make target differ from online first so the check is not trivially 0 = 0
    state = state.replace(target=jax.tree_util.tree_map(lambda x: x + 0.1, state.target))
    old_target = copy(state.target)
    new, _ = sac_update(state, make_batch(2), cfg)
    for t_old, c_new, t_new in zip(
        jax.tree_util.tree_leaves(old_target["rl"]),
        jax.tree_util.tree_leaves(new.critic["rl"]),
        jax.tree_util.tree_leaves(new.target["rl"]),
        strict=True,
    ):
        np.testing.assert_allclose(
            t_new, t_old + cfg.tau * (np.asarray(c_new) - t_old), rtol=1e-5, atol=1e-7
        )
        assert not np.allclose(t_new, t_old)


def test_omega_zero_leaves_il_untouched_and_costs_plain_sac():
    cfg = CFG
    state = init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg, use_il=True)
    before = copy(state)
    new, m = sac_update(state, make_batch(3, il=True), cfg)
    assert leaves_equal(new.critic["il"], before.critic["il"])
    assert leaves_equal(new.target["il"], before.target["il"])
    assert leaves_equal(new.critic_opt["il"], before.critic_opt["il"])
    assert leaves_equal(new.norm["il"], before.norm["il"])
    assert not leaves_equal(new.critic["rl"], before.critic["rl"])
    assert "critic_loss_il" not in m
    # the traced update of an agent with il critics is the plain agent's: same matmuls
    plain = init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg, use_il=False)

    def n_dots(st):
        jaxpr = jax.make_jaxpr(lambda s, b: sac_update(s, b, cfg))(st, make_batch(3))
        return str(jaxpr).count("dot_general")

    assert n_dots(copy(before)) == n_dots(plain) > 0


def test_omega_positive_trains_both_streams_and_needs_il_reward():
    cfg = SACConfig(omega=0.5, **SMALL)
    state = init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg, use_il=True)
    before = copy(state)
    with pytest.raises(ValueError, match="il_reward"):
        sac_update(init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg, use_il=True), make_batch(4), cfg)
    new, m = sac_update(state, make_batch(4, il=True), cfg)
    assert not leaves_equal(new.critic["il"], before.critic["il"])
    assert float(new.norm["il"].count) == B
    assert np.isfinite(float(m["critic_loss_il"]))
    with pytest.raises(ValueError, match="use_il"):
        init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg, use_il=False)


def test_same_seed_same_numbers_and_scan_equals_loop():
    cfg = CFG
    batches = make_batch(5, k=3)
    s1 = init_sac(jax.random.PRNGKey(7), OBS, ACT, cfg)
    s2 = init_sac(jax.random.PRNGKey(7), OBS, ACT, cfg)
    s3 = init_sac(jax.random.PRNGKey(8), OBS, ACT, cfg)
    assert leaves_equal(s1.policy, s2.policy)
    assert not leaves_equal(s1.policy, s3.policy)
    s1, _ = sac_update_many(s1, batches, cfg)
    for i in range(3):
        s2, _ = sac_update(s2, {k: v[i] for k, v in batches.items()}, cfg)
    for x, y in zip(jax.tree_util.tree_leaves(s1), jax.tree_util.tree_leaves(s2), strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-6)
    s4, _ = sac_update_many(init_sac(jax.random.PRNGKey(7), OBS, ACT, cfg), batches, cfg)
    assert leaves_equal(s1, s4)
    assert int(s1.step) == 3


def test_act_and_policy_mean_q():
    cfg = SACConfig(**SMALL)
    state = init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg, use_il=True)
    obs = jnp.ones(OBS)
    a_det = act(state, obs, jax.random.PRNGKey(1), cfg, deterministic=True)
    a1 = act(state.policy, obs, jax.random.PRNGKey(1), cfg, act_dim=ACT)
    a2 = act(state.policy, obs, jax.random.PRNGKey(2), cfg, act_dim=ACT)
    assert a_det.shape == (ACT,) and np.all(np.abs(a1) <= 1)
    assert not np.allclose(a1, a2)
    np.testing.assert_array_equal(a1, act(state, obs, jax.random.PRNGKey(1), cfg))
    mean, _ = GaussianPolicy(cfg.hidden_sizes, ACT).apply(state.policy, obs[None])
    np.testing.assert_allclose(a_det, np.tanh(mean[0]), rtol=1e-6)
    obs_b = jax.random.normal(jax.random.PRNGKey(3), (4, OBS))
    q_rl, q_il = jax.jit(lambda s, o: policy_mean_q(s, o, cfg))(state, obs_b)
    a = jnp.tanh(GaussianPolicy(cfg.hidden_sizes, ACT).apply(state.policy, obs_b)[0])
    net = CriticEnsemble(cfg.hidden_sizes)
    np.testing.assert_allclose(q_rl, net.apply(state.critic["rl"], obs_b, a).min(0), rtol=1e-5)
    np.testing.assert_allclose(q_il, net.apply(state.critic["il"], obs_b, a).min(0), rtol=1e-5)
    _, none = policy_mean_q(init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg), obs_b, cfg)
    assert none is None


def test_act_takes_the_action_size_from_the_state_or_the_caller():
    cfg = SACConfig(**SMALL)
    state = init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg)
    key, obs = jax.random.PRNGKey(1), jnp.ones((5, OBS))
    assert act(state, obs, key, cfg).shape == (5, ACT)
    assert act(state.policy, obs, key, cfg, act_dim=np.int64(ACT)).shape == (5, ACT)
    for bad in (None, 0, True, 2.0):  # a bare tree needs an explicit, positive integer size
        with pytest.raises(ValueError, match="act_dim"):
            act(state.policy, obs, key, cfg, act_dim=bad)
    with pytest.raises(ValueError, match="state's is"):
        act(state, obs, key, cfg, act_dim=ACT + 1)
    with pytest.raises(flax.errors.ScopeParamShapeError):  # a size that misfits the weights
        act(state.policy, obs, key, cfg, act_dim=ACT + 1)


def test_learns_one_step_bandit():
    """Terminal one-step task with reward -(a - 0.5)^2 per dim: the mean action goes to 0.5.
    With automatic entropy tuning towards a very low target, alpha must fall."""
    cfg = SACConfig(
        hidden_sizes=(32, 32),
        lr=3e-3,
        alpha=0.01,
        tau=0.05,
        auto_entropy=True,
        target_entropy=-20.0,
        rl_norm=NormalizerConfig(mode="none"),
    )
    state = init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg)
    rng = np.random.default_rng(0)
    k, n = 50, 64
    for _ in range(8):
        a = rng.uniform(-1, 1, size=(k, n, ACT)).astype(np.float32)
        b = {
            "obs": np.zeros((k, n, OBS), np.float32),
            "action": a,
            "reward": -np.sum((a - 0.5) ** 2, -1).astype(np.float32),
            "next_obs": np.zeros((k, n, OBS), np.float32),
            "done": np.ones((k, n), np.float32),
        }
        state, _ = sac_update_many(state, b, cfg)
    a_det = act(state, jnp.zeros(OBS), jax.random.PRNGKey(0), cfg, deterministic=True)
    np.testing.assert_allclose(a_det, 0.5, atol=0.15)
    assert float(jnp.exp(state.log_alpha)) < 0.01 * 0.5


def test_authors_preset_and_validation():
    a = SACConfig.authors()
    assert a.hidden_sizes == (256, 256, 256) and a.alpha == 0.05 and a.grad_clip_norm == 10.0
    assert a.rl_reward_scale == 0.05 and a.rl_norm.scale == 10.0 and a.rl_norm.shift == 1.0
    d = SACConfig()
    assert (d.hidden_sizes, d.lr, d.gamma, d.tau, d.alpha, d.q_weight_decay, d.batch_size) == (
        (256, 256),
        3e-4,
        0.99,
        0.005,
        0.2,
        1e-5,
        256,
    )
    assert not d.auto_entropy and d.grad_clip_norm is None
    for bad in [dict(omega=1.5), dict(tau=0.0), dict(gamma=1.0), dict(grad_clip_norm=-1.0)]:
        with pytest.raises(ValueError, match=next(iter(bad))):
            SACConfig(**bad)


def test_grad_clip_option_limits_critic_step():
    params = {"w": jnp.zeros(10)}
    grads = {"w": jnp.full(10, 1e3)}
    for clip, expected in [(None, 0.1 * 1e3 * np.sqrt(10)), (1e-3, 0.1 * 1e-3)]:
        cfg = SACConfig(grad_clip_norm=clip, q_weight_decay=0.0)
        tx = _critic_tx(cfg)
        _, opt = tx.update(grads, tx.init(params), params)
        mu = opt[-1][0].mu["w"]  # Adam first moment = (1 - b1) * (clipped) gradient
        np.testing.assert_allclose(np.linalg.norm(mu), expected, rtol=1e-4)
