"""One two-stream SAC update (Eqs. 12-13) recomputed by hand from the pre-update parameters.

The hand version uses its own MLP forward passes, normaliser arithmetic and first Adam step, so
a swap of the streams (rewards, normalisers, critics or the omega weights), a missing reward
scale, or a policy loss on the pre-update critics all change some compared number.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from cosil.agents.normalizer import NormalizerConfig, normalizer_state
from cosil.agents.sac import SACConfig, init_sac, sac_update
from cosil.imitation.cosil_update import cosil_update
from cosil.imitation.sail import SailConfig, init_sail, sail_reward, transitions

OBS, ACT, F, B, BE = 4, 2, 3, 32, 8
LR, WD, OMEGA, GAMMA, ALPHA, SCALE = 1e-2, 1e-4, 0.3, 0.9, 0.1, 0.05
# Different normalisers per stream (a swap shows); eps large enough that the reward scale
# does not cancel in the z-score.
RL_NORM = NormalizerConfig(mode="running", scale=2.0, shift=0.5, eps=0.5)
IL_NORM = NormalizerConfig(mode="running", scale=3.0, shift=-1.0, eps=1e-3)
CFG = SACConfig(
    hidden_sizes=(8, 8), lr=LR, gamma=GAMMA, tau=0.1, alpha=ALPHA, q_weight_decay=WD,
    omega=OMEGA, rl_reward_scale=SCALE, rl_norm=RL_NORM, il_norm=IL_NORM,
)  # fmt: skip
SAIL_CFG = SailConfig(hidden_sizes=(8,), batch_size=BE)
# Running statistics that already saw rewards, so the merge with the batch is exercised.
PRIOR = {"rl": (10.0, 0.02, 0.01), "il": (7.0, -0.5, 3.0)}  # count, mean, m2


def make_batch(seed: int) -> dict:
    rng = np.random.default_rng(seed)

    def f(*s):
        return rng.normal(size=s).astype(np.float32)

    return {
        "obs": f(B, OBS),
        "action": rng.uniform(-1, 1, (B, ACT)).astype(np.float32),
        "reward": f(B) * 3 + 1,
        "next_obs": f(B, OBS),
        "done": (np.arange(B) % 4 == 0).astype(np.float32),
        "il_reward": f(B) - 2,
        "feat": f(B, F),
        "next_feat": f(B, F),
    }


def fresh_state():
    state = init_sac(jax.random.PRNGKey(3), OBS, ACT, CFG, use_il=True)
    norm = {s: normalizer_state(*PRIOR[s]) for s in ("rl", "il")}
    return state.replace(norm=norm)


def copy(tree):
    return jax.tree_util.tree_map(np.array, tree)


# ------------------------------------------------------------------ the hand-written version


def mlp(layers: list[tuple], x):
    for w, b in layers[:-1]:
        x = jax.nn.relu(x @ w + b)
    w, b = layers[-1]
    return x @ w + b


def policy_layers(params) -> list[tuple]:
    p = params["params"]["MLP_0"]
    return [(p[f"Dense_{i}"]["kernel"], p[f"Dense_{i}"]["bias"]) for i in range(len(p))]


def q_twins(params, obs, action):
    """(2, B): each twin is its own MLP on concat(obs, action)."""
    p = params["params"]
    n = sum(k.startswith("kernel_") for k in p)
    x = jnp.concatenate([obs, action], -1)
    return jnp.stack(
        [mlp([(p[f"kernel_{i}"][m], p[f"bias_{i}"][m]) for i in range(n)], x)[:, 0] for m in (0, 1)]
    )


def sample(policy, obs, key):
    out = mlp(policy_layers(policy), obs)
    mean, log_std = out[:, :ACT], jnp.clip(out[:, ACT:], -20.0, 2.0)
    eps = jax.random.normal(key, mean.shape)
    u = mean + jnp.exp(log_std) * eps
    gauss = -0.5 * eps**2 - log_std - 0.5 * np.log(2 * np.pi)
    return jnp.tanh(u), jnp.sum(gauss - jnp.log(1 - jnp.tanh(u) ** 2), -1)


def normalised(prior, x, cfg: NormalizerConfig):
    """Fold x into (count, mean, m2) the textbook way, then scale * (z + shift)."""
    count, mean, m2 = prior
    n = count + len(x)
    new_mean = (count * mean + np.sum(x)) / n
    var = (m2 + count * mean**2 + np.sum(x.astype(np.float64) ** 2)) / n - new_mean**2
    z = (x - new_mean) / np.sqrt(var + cfg.eps)
    return cfg.scale * (z + cfg.shift), (n, new_mean, var)


def adam_first_step(params, grads, weight_decay: float):
    """optax (add_decayed_weights ->) adam from a fresh state: -lr g / (|g| + eps)."""
    return jax.tree_util.tree_map(
        lambda p, g: p - LR * (g + weight_decay * p) / (jnp.abs(g + weight_decay * p) + 1e-8),
        params,
        grads,
    )


def assert_step_matches(actual, before, grads, weight_decay: float) -> None:
    """The update equals the hand Adam step wherever the gradient is exactly zero (dead units)
    or clearly not (at round-off level sign(g) is arbitrary); everywhere it moved <= lr."""
    expected = adam_first_step(before, grads, weight_decay)
    flat = zip(
        jax.tree_util.tree_leaves(actual),
        jax.tree_util.tree_leaves(before),
        jax.tree_util.tree_leaves(expected),
        jax.tree_util.tree_leaves(grads),
        strict=True,
    )
    checked = total = 0
    for a, p, e, g in flat:
        g_eff = np.abs(np.asarray(g) + weight_decay * np.asarray(p))
        sure = (g_eff > 1e-5) | (g_eff == 0)
        np.testing.assert_allclose(np.asarray(a)[sure], np.asarray(e)[sure], rtol=0, atol=1e-6)
        assert np.all(np.abs(np.asarray(a) - p) <= LR * 1.001)
        checked, total = checked + sure.sum(), total + sure.size
    assert checked > 0.95 * total


def hand_update(before, batch):
    """Every number of one update of ``before`` on ``batch``, by hand."""
    _, k_next, k_pi = jax.random.split(before.rng, 3)
    r_rl, stats_rl = normalised(PRIOR["rl"], batch["reward"] * SCALE, RL_NORM)
    r_il, stats_il = normalised(PRIOR["il"], batch["il_reward"], IL_NORM)
    obs, act = batch["obs"], batch["action"]
    next_a, next_logp = sample(before.policy, batch["next_obs"], k_next)
    out = {"stats": {"rl": stats_rl, "il": stats_il}, "rewards": {"rl": r_rl, "il": r_il}}
    grads, new_critic = {}, {}
    for s, r in (("rl", r_rl), ("il", r_il)):
        q_next = jnp.min(q_twins(before.target[s], batch["next_obs"], next_a), 0)
        y = r + GAMMA * (1 - batch["done"]) * (q_next - ALPHA * next_logp)

        def loss(critic, y=y):
            return jnp.mean(jnp.sum(0.5 * (q_twins(critic, obs, act) - y) ** 2, 0))

        out[f"critic_loss_{s}"], grads[s] = jax.jit(jax.value_and_grad(loss))(before.critic[s])
        out[f"q_{s}"] = jnp.mean(q_twins(before.critic[s], obs, act))
        new_critic[s] = adam_first_step(before.critic[s], grads[s], WD)
    out["critic_grads"], out["critic"] = grads, new_critic

    def actor_loss(policy, critic):
        a, logp = sample(policy, obs, k_pi)
        q_rl = jnp.min(q_twins(critic["rl"], obs, a), 0)
        q_il = jnp.min(q_twins(critic["il"], obs, a), 0)
        return jnp.mean(ALPHA * logp - ((1 - OMEGA) * q_rl + OMEGA * q_il)), logp

    out["actor_loss"] = actor_loss = jax.jit(actor_loss)
    actor_grad = jax.jit(jax.value_and_grad(actor_loss, has_aux=True))
    (out["policy_loss"], logp), out["policy_grads"] = actor_grad(before.policy, new_critic)
    out["entropy"] = -jnp.mean(logp)
    return out


# ------------------------------------------------------------------------------- the tests


def test_two_stream_update_equals_the_hand_computation():
    state = fresh_state()
    before, batch = copy(state), make_batch(0)
    new, m = sac_update(state, batch, CFG)
    hand = hand_update(before, batch)

    for s in ("rl", "il"):
        # the stream's normaliser folded in its own (scaled) rewards
        count, mean, var = hand["stats"][s]
        got = new.norm[s]
        np.testing.assert_allclose([got.count, got.mean, got.var], [count, mean, var], rtol=1e-5)
        np.testing.assert_allclose(m[f"reward_{s}"], np.mean(hand["rewards"][s]), rtol=1e-5)
        # Eq. (12) on this stream's reward with its own target critics
        np.testing.assert_allclose(m[f"critic_loss_{s}"], hand[f"critic_loss_{s}"], rtol=1e-5)
        np.testing.assert_allclose(m[f"q_{s}"], hand[f"q_{s}"], rtol=1e-5, atol=1e-6)
        assert_step_matches(new.critic[s], before.critic[s], hand["critic_grads"][s], WD)
    # The hand rewards of the two streams really differ, and so do their losses.
    assert abs(float(m["critic_loss_rl"]) - float(m["critic_loss_il"])) > 0.1

    # Eq. (13) with the freshly updated critics (and the entropy term).
    np.testing.assert_allclose(m["policy_loss"], hand["policy_loss"], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(m["entropy"], hand["entropy"], rtol=1e-5)
    np.testing.assert_allclose(
        hand["actor_loss"](before.policy, copy(new.critic))[0], m["policy_loss"], rtol=1e-5
    )
    assert_step_matches(new.policy, before.policy, hand["policy_grads"], 0.0)
    # The comparisons above can tell the alternatives apart: the pre-update critics, or the
    # omega weights swapped between the streams, give clearly different policy losses.
    stale = float(hand["actor_loss"](before.policy, before.critic)[0])
    swapped = float(
        hand["actor_loss"](before.policy, {"rl": new.critic["il"], "il": new.critic["rl"]})[0]
    )
    for other in (stale, swapped):
        assert abs(other - float(m["policy_loss"])) > 1e-3 * (1 + abs(other))

    # Targets: Polyak towards the updated critics of the same stream.
    for s in ("rl", "il"):
        for t_old, c_new, t_new in zip(
            jax.tree_util.tree_leaves(before.target[s]),
            jax.tree_util.tree_leaves(new.critic[s]),
            jax.tree_util.tree_leaves(new.target[s]),
            strict=True,
        ):
            np.testing.assert_allclose(t_new, t_old + 0.1 * (c_new - t_old), rtol=1e-5, atol=1e-7)


def test_fused_cosil_update_is_the_sac_update_on_the_updated_rho_reward():
    # The fused update = one SAIL step, then exactly the SAC update above with the raw Eq. (10)
    # reward of the updated rho as il_reward (the batch's own il_reward is ignored).
    batch = make_batch(1)
    expert = {k: np.asarray(batch[k][:BE]) + 2 for k in ("feat", "next_feat")}
    sail = init_sail(jax.random.PRNGKey(5), F, SAIL_CFG)
    s1, t1, m1 = cosil_update(fresh_state(), sail, batch, expert, CFG, SAIL_CFG)
    r = sail_reward(
        t1.params, batch["feat"], batch["next_feat"],
        transitions(expert["feat"], expert["next_feat"]), SAIL_CFG,
    )  # fmt: skip
    s2, m2 = sac_update(fresh_state(), dict(batch, il_reward=np.asarray(r)), CFG)
    for name in ("policy_loss", "critic_loss_rl", "critic_loss_il", "reward_rl", "reward_il"):
        np.testing.assert_allclose(m1[name], m2[name], rtol=1e-5, atol=1e-6)
    for x, y in zip(jax.tree_util.tree_leaves(s1), jax.tree_util.tree_leaves(s2), strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-6)
    # ... and not the update with the batch's il_reward
    _, m3 = sac_update(fresh_state(), batch, CFG)
    assert not np.allclose(m1["critic_loss_il"], m3["critic_loss_il"])
