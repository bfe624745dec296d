"""Eq. (14) at each candidate's own start states: every robot's start-state rule against real
resets, the surrogate built over them, and its check against the designs' realised scores."""

from __future__ import annotations

import hopper_robot
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import cosil
from cosil.coadapt.presets import make_config
from cosil.design.surrogate import design_objective, surrogate_rank_corr
from cosil.envs import ROBOTS, register_robot
from cosil.envs.start_states import root_height_rule

ROBOT_NAMES = ("halfcheetah", "walker", "humanoid", "go1")
# Humanoid's parts that are not exact (see HumanoidEnv.start_obs_rule), with their bounds.
HUMANOID_INEXACT = {"cinert": 0.15, "cvel": 0.01}


def pairs(env, n: int, seed: int = 1):
    """``n`` pairs of random designs with a reset of each under the same noise (seed)."""
    lo, hi = env.design_space.low, env.design_space.high
    rng = np.random.default_rng(seed)
    for s in range(n):
        a, b = lo + rng.random((2, lo.size)) * (hi - lo)
        obs_a, _ = env.reset(seed=s, options={"design": a})
        obs_b, _ = env.reset(seed=s, options={"design": b})
        yield a, b, obs_a.astype(np.float32), obs_b.astype(np.float32)


def moved(rule, obs, old, new):
    """``obs`` moved to ``new`` as the optimiser does it: design entries swapped, then the rule."""
    out = np.array(obs, np.float32)
    out[-new.size :] = new
    return np.asarray(rule(np, out, old.astype(np.float32), new.astype(np.float32)))


def parts(env) -> dict[str, slice]:
    edges = np.cumsum([0, *env.observation_structure.values()])
    return {k: slice(edges[i], edges[i + 1]) for i, k in enumerate(env.observation_structure)}


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_a_moved_start_observation_equals_a_real_reset_of_the_candidate(robot):
    env = cosil.envs.make(robot).unwrapped
    rule = env.start_obs_rule()
    inexact = HUMANOID_INEXACT if robot == "humanoid" else {}
    exact = np.ones(env.observation_space.shape[0], bool)
    for name in inexact:
        exact[parts(env)[name]] = False
    worst_swapped = 0.0
    for a, b, obs_a, obs_b in pairs(env, 12):
        got = moved(rule, obs_a, a, b)
        np.testing.assert_allclose(got[exact], obs_b[exact], rtol=1e-6, atol=1e-5)
        for name, bound in inexact.items():
            assert np.max(np.abs(got[parts(env)[name]] - obs_b[parts(env)[name]])) < bound
        swapped = obs_a.copy()
        swapped[-b.size :] = b
        worst_swapped = max(worst_swapped, float(np.max(np.abs(swapped - obs_b)[exact])))
    # The swapped states are far from the candidate's (a tall design at a short one's height).
    assert worst_swapped > 0.05


def test_the_rule_is_the_same_in_jax_and_leaves_the_env_as_it_was():
    env = cosil.envs.make("walker").unwrapped
    design = env.design_space.low + 0.3 * (env.design_space.high - env.design_space.low)
    env.reset(seed=0, options={"design": design})
    before = (env.model.geom_size.copy(), env.init_qpos.copy(), env.height_scale)
    rule = env.start_obs_rule()
    after = (env.model.geom_size, env.init_qpos, env.height_scale)
    assert all(np.array_equal(x, y) for x, y in zip(before, after, strict=True))
    (a, b, obs_a, _), *_ = pairs(env, 1)
    in_jax = rule(jnp, jnp.asarray(obs_a), jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32))
    np.testing.assert_allclose(np.asarray(in_jax), rule(np, obs_a, a, b), rtol=1e-6)


def test_the_example_robot_of_your_own_says_its_rule(monkeypatch):
    monkeypatch.setitem(ROBOTS, "hopper", ROBOTS.get("hopper"))
    register_robot("hopper", "cosil/Hopper-v0", "hopper_robot:HopperEnv", 1000)
    env = hopper_robot.HopperEnv()
    rule = env.start_obs_rule()
    for a, b, obs_a, obs_b in pairs(env, 5):
        np.testing.assert_allclose(moved(rule, obs_a, a, b), obs_b, rtol=1e-6, atol=1e-5)


class SilentHopper(hopper_robot.HopperEnv):
    """A robot of your own that does not say how its start depends on its design."""

    start_obs_rule = cosil.envs.CoDesignEnv.start_obs_rule


class BentHopper(hopper_robot.HopperEnv):
    """Geometry not affine in the design: the leg's length enters squared."""

    def _geometry(self, design):
        out = super()._geometry(design)
        thigh, leg = design
        out["body", "leg", "pos"] = np.array([0, 0, -(thigh + leg**2)])
        return out


def test_candidate_states_are_refused_for_a_robot_that_does_not_say_how(monkeypatch):
    monkeypatch.setitem(ROBOTS, "silenthopper", None)
    register_robot("silenthopper", "cosil/SilentHopper-v0", f"{__name__}:SilentHopper", 1000)
    with pytest.raises(ValueError, match=r"surrogate_states = 'candidate'.*start_obs_rule"):
        make_config("silenthopper", "cosil")
    config = make_config("silenthopper", "cosil", surrogate_states="swapped")
    assert config.design.surrogate_states == "swapped"
    assert make_config("walker", "cosil").design.surrogate_states == "candidate"  # the default


def test_a_geometry_not_affine_in_the_design_is_refused_naming_what_to_add():
    env = BentHopper()
    with pytest.raises(ValueError, match=r"not affine in the design.*start_obs_rule\(\)"):
        root_height_rule(env, height_index=0)


def height_q(obs):
    """A critic whose value is the start height: Eq. 14 becomes the mean start height."""
    return obs[:, 0], None


@pytest.mark.parametrize("robot", ["walker", "go1"])
def test_eq14_averages_over_the_candidates_own_start_states(robot):
    env = cosil.envs.make(robot).unwrapped
    lo, hi = env.design_space.low, env.design_space.high
    rng = np.random.default_rng(3)
    starts = np.asarray(
        [env.reset(seed=s, options={"design": lo + rng.random(lo.size) * (hi - lo)})[0]
         for s in range(8)], np.float32,
    )  # fmt: skip
    candidates = lo + rng.random((4, lo.size)) * (hi - lo)
    d, dim = lo.size, starts.shape[1]
    own = design_objective(height_q, starts, (dim - d, dim), 0.0, rule=env.start_obs_rule())
    swapped = design_objective(height_q, starts, (dim - d, dim), 0.0)
    got = np.asarray(own(jnp.asarray(candidates, jnp.float32)))
    real = [np.mean([env.reset(seed=s, options={"design": c})[0][0] for s in range(8)])
            for c in candidates]  # fmt: skip
    np.testing.assert_allclose(got, real, rtol=1e-5)
    # swapped: every candidate at the recorded heights, whatever its legs
    same = np.asarray(swapped(jnp.asarray(candidates, jnp.float32)))
    np.testing.assert_allclose(same, starts[:, 0].mean(), rtol=1e-6)


def test_the_surrogate_rank_correlation_with_realised_scores():
    def design_sum(obs):  # a surrogate that prefers large designs
        return obs[:, -2:].sum(axis=1), None

    starts = np.zeros((4, 5), np.float32)
    objective = design_objective(design_sum, starts, (3, 5), 0.0)
    designs = np.array([[0.1, 0.2], [0.3, 0.1], [0.5, 0.5], [0.9, 0.2]])
    agree = surrogate_rank_corr(objective, designs, designs.sum(axis=1) ** 2)
    assert agree == {"surrogate_rank_corr": pytest.approx(1.0), "surrogate_rank_n": 4}
    disagree = surrogate_rank_corr(objective, designs, np.array([4.0, 3.0, 1.0, 2.0]))
    assert disagree["surrogate_rank_corr"] == pytest.approx(-0.8)
    assert surrogate_rank_corr(objective, designs[:2], np.ones(2))["surrogate_rank_corr"] is None
    flat = surrogate_rank_corr(objective, designs, np.ones(4))  # ties everywhere: undefined
    assert flat == {"surrogate_rank_corr": None, "surrogate_rank_n": 4}


def test_mujoco_is_not_needed_by_the_rule_inside_the_optimiser():
    # The rule is a function of arrays and constants only: hashable, with no model inside.
    rule = cosil.envs.make("humanoid").unwrapped.start_obs_rule()
    assert hash(rule) == hash(rule)
    assert not any(isinstance(v, mujoco.MjModel) for v in vars(rule).values())
