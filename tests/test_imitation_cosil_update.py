"""The fused CoSIL update: SAIL step + Eq. (10) reward + SAC step with both streams."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from cosil.agents.normalizer import NormalizerConfig
from cosil.agents.sac import SACConfig, init_sac
from cosil.imitation.cosil_update import cosil_update, cosil_update_many
from cosil.imitation.sail import SailConfig, init_sail, rho, sail_reward, transitions

OBS, ACT, F, B, BE = 5, 2, 3, 16, 8
SAC_CFG = SACConfig(hidden_sizes=(16, 16), omega=0.5)
SAIL_CFG = SailConfig(hidden_sizes=(16,), batch_size=BE)


def batches(seed: int, k: int | None = None) -> tuple[dict, dict]:
    rng = np.random.default_rng(seed)
    lead = (B,) if k is None else (k, B)
    elead = (BE,) if k is None else (k, BE)

    def f(*s):
        return rng.normal(size=s).astype(np.float32)

    b = {
        "obs": f(*lead, OBS),
        "action": rng.uniform(-1, 1, (*lead, ACT)).astype(np.float32),
        "reward": f(*lead),
        "next_obs": f(*lead, OBS),
        "done": np.zeros(lead, np.float32),
        "feat": f(*lead, F),
        "next_feat": f(*lead, F),
    }
    return b, {"feat": f(*elead, F) + 2, "next_feat": f(*elead, F) + 2}


def copy(tree):
    return jax.tree_util.tree_map(np.array, tree)


def test_cosil_update_trains_all_parts_with_the_updated_rho():
    s = init_sac(jax.random.PRNGKey(0), OBS, ACT, SAC_CFG, use_il=True)
    t = init_sail(jax.random.PRNGKey(1), F, SAIL_CFG)
    before_s, before_t = copy(s), copy(t)
    b, e = batches(0)
    s2, t2, m = cosil_update(s, t, b, e, SAC_CFG, SAIL_CFG)
    for name in ("rl", "il"):
        assert not np.allclose(
            jax.tree_util.tree_leaves(s2.critic[name])[0],
            jax.tree_util.tree_leaves(before_s.critic[name])[0],
        )
    assert not np.allclose(
        jax.tree_util.tree_leaves(t2.params)[0], jax.tree_util.tree_leaves(before_t.params)[0]
    )
    # the raw il reward is Eq. (10) from the rho after this update's SAIL step
    r = sail_reward(
        t2.params, b["feat"], b["next_feat"], transitions(e["feat"], e["next_feat"]), SAIL_CFG
    )
    np.testing.assert_allclose(m["raw_reward_il"], np.mean(r), rtol=1e-4, atol=1e-6)
    assert float(s2.norm["il"].count) == B and float(s2.norm["rl"].count) == B
    assert np.isfinite(float(m["sail_gp"])) and np.isfinite(float(m["critic_loss_il"]))
    assert rho(t2.params, transitions(b["feat"], b["next_feat"]), SAIL_CFG).shape == (B,)


def test_cosil_many_equals_sequential_and_is_deterministic():
    b, e = batches(1, k=3)
    s, t = (
        init_sac(jax.random.PRNGKey(0), OBS, ACT, SAC_CFG, use_il=True),
        init_sail(jax.random.PRNGKey(1), F, SAIL_CFG),
    )
    s1, t1, _ = cosil_update_many(s, t, b, e, SAC_CFG, SAIL_CFG)
    s, t = (
        init_sac(jax.random.PRNGKey(0), OBS, ACT, SAC_CFG, use_il=True),
        init_sail(jax.random.PRNGKey(1), F, SAIL_CFG),
    )
    for i in range(3):
        s, t, _ = cosil_update(
            s,
            t,
            {k: v[i] for k, v in b.items()},
            {k: v[i] for k, v in e.items()},
            SAC_CFG,
            SAIL_CFG,
        )
    for x, y in zip(
        jax.tree_util.tree_leaves((s1, t1)), jax.tree_util.tree_leaves((s, t)), strict=True
    ):
        np.testing.assert_allclose(x, y, rtol=1e-4, atol=1e-6)


def test_cosil_update_rejects_omega_zero_and_runs_prior():
    b, e = batches(2)
    cfg0 = SACConfig(hidden_sizes=(16, 16), omega=0.0)
    with pytest.raises(ValueError, match="omega"):
        cosil_update(
            init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg0, use_il=True),
            init_sail(jax.random.PRNGKey(1), F, SAIL_CFG),
            b,
            e,
            cfg0,
            SAIL_CFG,
        )
    sail_p = SailConfig(
        hidden_sizes=(16,), batch_size=BE, use_prior=True, design_dim=2, prior_hidden_sizes=(16,)
    )
    cfg = SACConfig(hidden_sizes=(16, 16), omega=0.5, rl_norm=NormalizerConfig(mode="batch"))
    s = init_sac(jax.random.PRNGKey(0), OBS, ACT, cfg, use_il=True)
    t = init_sail(jax.random.PRNGKey(1), F, sail_p, act_dim=ACT)
    inv0 = copy(t.prior.inv)
    _, t2, m = cosil_update(s, t, b, e, cfg, sail_p)
    assert np.isfinite(float(m["prior_inv_loss"])) and np.isfinite(float(m["prior_fwd_loss"]))
    assert not np.allclose(
        jax.tree_util.tree_leaves(t2.prior.inv)[0], jax.tree_util.tree_leaves(inv0)[0]
    )
