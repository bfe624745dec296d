"""What an online episode stores in C: done is 1 exactly at a termination, 0 at a time-limit cut.

SAC bootstraps through a time-limit cut (the state after it still has a value) but not through
a termination, so storing done = 1 at a cut, or 0 at a fall, biases every target after it.
"""

from __future__ import annotations

import jax
import numpy as np
import pytest

from cosil.coadapt.learner import learner_for, make_env
from cosil.coadapt.online import OnlineAgent, train_episode, transition_buffer
from cosil.coadapt.presets import make_config


def episodes(robot: str, max_steps: int, n: int, seed: int = 0):
    """``n`` episodes of uniformly random actions (no updates: C never holds a batch), each
    in a buffer of its own; yields (episode, rows of C)."""
    big = 10**6
    config = make_config(
        robot, "coadapt", "smoke", max_episode_steps=max_steps, random_steps=big,
        batch_size=big, buffer_capacity=big,
    )  # fmt: skip
    env, learner = make_env(config), learner_for(config)
    env.reset(seed=seed, options={"design": env.default_design})
    online = OnlineAgent(learner.init_agent(jax.random.PRNGKey(seed)), None)
    rng = np.random.default_rng(seed)
    dims = env.observation_space.shape[0], env.action_space.shape[0], env.feature_dim
    for i in range(n):
        current = transition_buffer(max_steps, *dims, max_steps)
        ep = train_episode(
            env, learner, online, current, current, None, rng, jax.random.PRNGKey(i), imitate=False
        )
        assert online.updates == 0
        yield ep, {k: np.asarray(a[: len(current)]) for k, a in current.arrays.items()}


def check_rows(ep, rows) -> None:
    """One row per step, chained, summing to the episode's return."""
    assert len(rows["done"]) == ep.length
    np.testing.assert_array_equal(rows["next_obs"][:-1], rows["obs"][1:])
    np.testing.assert_array_equal(rows["next_feat"][:-1], rows["feat"][1:])
    np.testing.assert_array_equal(rows["feat"], ep.features[:-1])
    np.testing.assert_array_equal(rows["next_feat"], ep.features[1:])
    np.testing.assert_allclose(np.sum(rows["reward"], dtype=np.float64), ep.env_return, rtol=1e-5)


def test_done_is_one_exactly_at_the_terminal_transition():
    # Random actions topple the walker long before 1000 steps; the test requires it to.
    fell = 0
    for ep, rows in episodes("walker", 1000, 3):
        assert ep.length < 1000, "the walker did not fall: no termination was tested"
        check_rows(ep, rows)
        expected = np.zeros(ep.length, np.float32)
        expected[-1] = 1.0
        np.testing.assert_array_equal(rows["done"], expected)
        fell += 1
    assert fell == 3


def test_done_is_zero_at_a_time_limit_cut():
    # The walker cut after 5 steps (too soon to fall) and the cheetah (which never terminates)
    # after 25: the last row, the cut, is not a termination.
    for robot, steps in (("walker", 5), ("halfcheetah", 25)):
        for ep, rows in episodes(robot, steps, 2):
            assert ep.length == steps and not ep.unstable
            check_rows(ep, rows)
            np.testing.assert_array_equal(rows["done"], np.zeros(steps, np.float32))


def test_each_env_step_is_one_compiled_call(monkeypatch) -> None:
    """Store, update and next action in one dispatch a step; only an episode's first action
    is a call of its own (on a GPU, kernel launches and syncs bound the loop)."""
    import cosil.coadapt.online as online_module

    config = make_config("halfcheetah", "coadapt", "smoke", random_steps=0)
    env, learner = make_env(config), learner_for(config)
    env.reset(seed=0, options={"design": env.default_design})
    agent = OnlineAgent(learner.init_agent(jax.random.PRNGKey(0)), None)
    dims = env.observation_space.shape[0], env.action_space.shape[0], env.feature_dim
    C = transition_buffer(1000, *dims, config.schedule.max_episode_steps)
    calls = {"step": 0, "act": 0}
    real_step, real_act = online_module.individual_step, learner.act

    def counted_step(*args, **kwargs):
        calls["step"] += 1
        return real_step(*args, **kwargs)

    def counted_act(*args, **kwargs):
        calls["act"] += 1
        return real_act(*args, **kwargs)

    monkeypatch.setattr(online_module, "individual_step", counted_step)
    monkeypatch.setattr(learner, "act", counted_act)
    rng = np.random.default_rng(0)
    for i in range(2):
        ep = train_episode(
            env, learner, agent, C, None, None, rng, jax.random.PRNGKey(i), imitate=False
        )
        assert calls == {"step": ep.length * (i + 1), "act": i + 1}
    assert agent.updates > 0 and len(C) == 2 * ep.length


@pytest.mark.parametrize("fraction", [0.5, 0.0])
def test_individual_batches_mix_in_P_only_when_asked(monkeypatch, fraction) -> None:
    """``individual_p_fraction`` > 0 (the Co-Adaptation code's 90/10): every update step
    samples P beside C, split as asked; 0: P is never handed to the step."""
    import cosil.coadapt.online as online_module

    config = make_config("halfcheetah", "coadapt", "smoke", random_steps=0,
                         individual_p_fraction=fraction)  # fmt: skip
    env, learner = make_env(config), learner_for(config)
    env.reset(seed=0, options={"design": env.default_design})
    agent = OnlineAgent(learner.init_agent(jax.random.PRNGKey(0)), None)
    dims = env.observation_space.shape[0], env.action_space.shape[0], env.feature_dim
    C = transition_buffer(1000, *dims, config.schedule.max_episode_steps)
    P = transition_buffer(1000, *dims)
    rng = np.random.default_rng(0)
    P.add_rows({k: rng.normal(size=(100, *a.shape[1:])) for k, a in P.arrays.items()}, 100)
    seen, real_step = [], online_module.individual_step

    def spy(agent_, sail, C_, stage, P_, *rest):
        seen.append((rest[-2], P_))  # (update, the P it was given)
        return real_step(agent_, sail, C_, stage, P_, *rest)

    monkeypatch.setattr(online_module, "individual_step", spy)
    train_episode(env, learner, agent, C, P, None, rng, jax.random.PRNGKey(1), imitate=False)
    given = [p for update, p in seen if update]
    assert agent.updates > 0 and len(given) == agent.updates
    if fraction:
        assert learner.step_settings.counts == (8, 8)  # half of the smoke batch of 16 from P
        assert all(p is P.buf for p in given)
    else:
        assert learner.step_settings.counts == (16,)
        assert all(p is None for _, p in seen)
