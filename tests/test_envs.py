"""The design-parameterised robots: exactness, designs, features, validation, rendering."""

from __future__ import annotations

import contextlib

import gymnasium as gym
import mujoco
import mujoco.viewer
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cosil
from cosil.envs import ROBOTS

STOCK = {"halfcheetah": "HalfCheetah-v5", "walker": "Walker2d-v5", "humanoid": "Humanoid-v5"}
ROBOT_NAMES = list(STOCK)
#: The stock v5 healthy torso-height ranges (at the stock design).
HEALTHY_Z = {"walker": (0.8, 2.0), "humanoid": (1.0, 2.0)}


def make(robot: str, **kwargs):
    return cosil.envs.make(robot, **kwargs).unwrapped


def corners(env) -> list[np.ndarray]:
    lo, hi = env.design_space.low, env.design_space.high
    alternating = np.where(np.arange(lo.size) % 2 == 0, lo, hi)
    rng = np.random.default_rng(0)
    return [lo, hi, alternating, np.where(alternating == lo, hi, lo), rng.uniform(lo, hi)]


def split(obs: np.ndarray, structure: dict[str, int]) -> dict[str, np.ndarray]:
    """The observation cut into the parts ``observation_structure`` names."""
    ends = np.cumsum(list(structure.values()))
    return dict(zip(structure, np.split(obs, ends[:-1]), strict=True))


def floor_clearance(model: mujoco.MjModel, qpos: np.ndarray) -> float:
    """Signed distance between the floor and the nearest robot geom at ``qpos``, by MuJoCo's
    own collision functions (independent of the env's geometric bound)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    (floor,) = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    robot = np.flatnonzero(model.geom_bodyid > 0)
    return min(mujoco.mj_geomDistance(model, data, int(floor), int(g), 10.0, None) for g in robot)


def expected_from_stock(robot: str, reward: float, info: dict, obs: np.ndarray):
    """The reward and terms our env must give, computed from the stock v5 env's numbers."""
    if robot == "halfcheetah":  # Eq. (15): the stock reward clipped at zero
        keys = ("x_position", "x_velocity", "reward_forward", "reward_ctrl")
        return max(reward, 0.0), {k: info[k] for k in keys}
    if robot == "walker":  # Eq. (16): alive-gated velocity and survival, angle cost
        alive = float(obs[0] > 0.5)
        terms = {
            "x_position": info["x_position"],
            "x_velocity": info["x_velocity"],
            "reward_forward": alive * info["reward_forward"],
            "reward_survive": alive * 1.0,
            "reward_angle": -0.1 * abs(obs[1]),
        }
        return terms["reward_forward"] + terms["reward_survive"] + terms["reward_angle"], terms
    keys = ("x_velocity", "reward_forward", "reward_ctrl", "reward_contact", "reward_survive")
    return reward, {k: info[k] for k in keys}  # Eq. (17) is the stock reward


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_check_env(robot):
    check_env(make(robot), skip_render_check=True)


def test_registered_ids():
    for robot, env_id in [
        ("halfcheetah", "cosil/HalfCheetah-v0"),
        ("walker", "cosil/Walker-v0"),
        ("humanoid", "cosil/Humanoid-v0"),
    ]:
        assert ROBOTS[robot].env_id == env_id
        env = gym.make(env_id)
        assert env.spec.max_episode_steps == 1000


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_default_design_reproduces_stock_gymnasium_bit_for_bit(robot):
    """State, observation, termination, reward and reward terms at every step of 1000."""
    env, stock = make(robot), gym.make(STOCK[robot]).unwrapped
    obs, _ = env.reset(seed=7)
    stock_obs, _ = stock.reset(seed=7)
    np.testing.assert_array_equal(obs, np.concatenate([stock_obs, env.default_design]))
    actions = np.random.default_rng(1).uniform(-1, 1, (1000, *env.action_space.shape))
    terminations = 0
    for t, action in enumerate(actions):
        obs, reward, terminated, _, info = env.step(action)
        terminations += terminated
        stock_obs, stock_reward, stock_terminated, _, stock_info = stock.step(action)
        assert np.array_equal(env.data.qpos, stock.data.qpos), f"qpos differs at step {t}"
        assert np.array_equal(env.data.qvel, stock.data.qvel), f"qvel differs at step {t}"
        parts = split(obs, env.observation_structure)
        assert np.array_equal(obs[: stock_obs.size], stock_obs), f"obs differs at step {t}"
        np.testing.assert_array_equal(parts["design"], env.default_design)
        assert terminated == stock_terminated, f"termination differs at step {t}"
        expected, terms = expected_from_stock(robot, stock_reward, stock_info, stock_obs)
        assert reward == pytest.approx(expected, rel=1e-12, abs=1e-12), f"step {t}"
        assert {k: info[k] for k in terms} == terms, f"reward terms differ at step {t}"
    # Random actions topple Walker and Humanoid, so termination was compared both ways.
    assert (terminations > 0) == (robot != "halfcheetah")


@pytest.mark.parametrize("robot", [*ROBOT_NAMES, "go1"])
def test_observation_structure_adds_up_and_names_the_parts(robot):
    env = make(robot)
    structure = env.observation_structure
    assert list(structure)[-1] == "design" and structure["design"] == env.default_design.size
    assert sum(structure.values()) == env.observation_space.shape[0]
    design, other = corners(env)[4], corners(env)[2]
    obs, _ = env.reset(seed=0, options={"design": design})
    for _ in range(2):  # after a reset with a design, then after set_design between episodes
        obs, *_ = env.step(env.action_space.sample())
        parts, d = split(obs, structure), env.data
        np.testing.assert_array_equal(parts["design"], env.design)
        np.testing.assert_array_equal(parts["qpos"], d.qpos[-structure["qpos"] :])
        qvel = np.clip(d.qvel, -10, 10) if robot == "walker" else d.qvel
        np.testing.assert_array_equal(parts["qvel"], qvel)
        for name in ("cinert", "cvel", "cfrc_ext"):  # Humanoid: per body but the world
            if name in parts:
                np.testing.assert_array_equal(parts[name], getattr(d, name)[1:].ravel())
        if "qfrc_actuator" in parts:
            np.testing.assert_array_equal(parts["qfrc_actuator"], d.qfrc_actuator[6:])
        env.set_design(other)
        obs, _ = env.reset(seed=1)
        np.testing.assert_array_equal(split(obs, structure)["design"], other)


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_observation_is_state_with_design_appended(robot):
    env = make(robot)
    design = corners(env)[4]
    obs, info = env.reset(seed=0, options={"design": design})
    np.testing.assert_array_equal(obs[-design.size :], design)
    np.testing.assert_array_equal(env.design, design)
    np.testing.assert_array_equal(info["design"], design)
    obs, _, _, _, info = env.step(env.action_space.sample())
    np.testing.assert_array_equal(obs[-design.size :], design)
    assert obs.shape == env.observation_space.shape
    assert info["features"].shape == (env.feature_dim,)


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_designs_across_the_box_start_on_the_floor_and_stay_finite(robot):
    env = make(robot)
    stock_clearance = floor_clearance(env.model, env.init_qpos)
    assert stock_clearance > 0
    rng = np.random.default_rng(2)
    for design in corners(env):
        env.set_design(design)
        env.reset(seed=0)
        # The lowest geom keeps the stock clearance: neither inside the floor nor dropped.
        assert floor_clearance(env.model, env.init_qpos) == pytest.approx(stock_clearance, abs=1e-9)
        for _ in range(1000):
            obs, reward, _, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
            assert not info["unstable"], f"{design} went unstable"
            assert np.all(np.isfinite(obs)) and np.isfinite(reward)
            assert np.all(np.isfinite(info["features"]))


@pytest.mark.parametrize("robot", ["walker", "humanoid"])
def test_every_corner_design_starts_healthy(robot):
    env = make(robot)
    for design in corners(env):
        env.reset(seed=0, options={"design": design})
        _, _, terminated, _, _ = env.step(np.zeros(env.action_space.shape))
        assert not terminated, f"{design} is unhealthy at its start"


def _scaled_limbs(robot: str, design: np.ndarray, s: float) -> np.ndarray:
    scaled = design.copy()
    if robot == "walker":
        scaled[1:] *= s  # the legs; the torso is not part of any marker chain
    else:
        scaled *= s
    return scaled


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_features_invariant_to_scaling_the_limbs(robot):
    markers = {"halfcheetah": ("foot", "knee"), "walker": ("foot", "knee")}
    env_a = make(robot, markers=markers.get(robot, ("foot", "hand", "knee")))
    env_b = make(robot, markers=markers.get(robot, ("foot", "hand", "knee")))
    env_b.set_design(_scaled_limbs(robot, env_b.default_design, 1.6))
    env_a.reset(seed=3)
    env_b.reset(seed=3)
    rng = np.random.default_rng(4)
    for _ in range(5):  # the same joint angles and velocities, several random poses
        qpos = env_a.init_qpos + rng.uniform(-0.3, 0.3, env_a.model.nq)
        qvel = rng.normal(0, 1, env_a.model.nv)
        env_a.set_state(qpos, qvel)
        env_b.set_state(qpos, qvel)
        np.testing.assert_allclose(env_a.marker_features(), env_b.marker_features(), atol=1e-9)


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_features_are_unit_scale(robot):
    env = make(robot)
    rng = np.random.default_rng(5)
    positions = []
    for design in corners(env):
        env.reset(seed=1, options={"design": design})
        for _ in range(200):
            _, _, terminated, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
            per_marker = info["features"].reshape(-1, 4 if env.planar else 6)
            positions.append(per_marker[:, : per_marker.shape[1] // 2])
            if terminated:
                break
    distance = np.linalg.norm(np.concatenate(positions), axis=1)
    # A marker never gets farther from its limb base than the limb is long (plus foot size).
    assert distance.max() < 1.5
    assert distance.mean() > 0.2


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_bad_designs_raise_and_rebuild_nothing(robot):
    env = make(robot)
    env.reset(seed=0)
    model, design = env.model, env.design.copy()
    n = design.size
    bad = {
        "wrong length": (np.ones(n + 1), "got shape"),
        "nan": (np.where(np.arange(n) == 1, np.nan, design), "design[1]"),
        "inf": (np.where(np.arange(n) == 0, np.inf, design), "design[0]"),
        "too big": (np.where(np.arange(n) == n - 1, 10.0, design), f"design[{n - 1}]"),
        "too small": (np.where(np.arange(n) == 0, 1e-4, design), "design[0]"),
    }
    for case, (value, expected) in bad.items():
        with pytest.raises(ValueError, match=robot) as err:
            env.set_design(value)
        assert expected in str(err.value), case
        if case.startswith("too"):
            i = 0 if case == "too small" else n - 1
            low, high = env.design_space.low[i], env.design_space.high[i]
            assert f"bounds [{low:.6g}, {high:.6g}]" in str(err.value)
        assert env.model is model
        np.testing.assert_array_equal(env.design, design)
    with pytest.raises(ValueError, match="design"):
        env.reset(options={"design": np.ones(n + 2)})


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_set_design_then_reset_equals_a_fresh_env(robot):
    reused, design = make(robot), corners(make(robot))[3]
    reused.reset(seed=9)
    for _ in range(10):
        reused.step(reused.action_space.sample())
    reused.set_design(design)
    with pytest.raises(RuntimeError, match="reset"):
        reused.step(reused.action_space.sample())
    fresh = make(robot, design=design)
    obs_a, _ = reused.reset(seed=11)
    obs_b, _ = fresh.reset(seed=11)
    np.testing.assert_array_equal(obs_a, obs_b)
    for action in np.random.default_rng(6).uniform(-1, 1, (100, *reused.action_space.shape)):
        a, ra, *_ = reused.step(action)
        b, rb, *_ = fresh.step(action)
        np.testing.assert_array_equal(a, b)
        assert ra == rb


def test_halfcheetah_reward_is_eq15():
    env = make("halfcheetah")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    seen_clip = False
    for _ in range(200):
        action = rng.uniform(-1, 1, 6)
        x0 = env.data.qpos[0]
        _, reward, _, _, info = env.step(action)
        velocity = (env.data.qpos[0] - x0) / env.dt
        assert info["x_velocity"] == pytest.approx(velocity)
        assert reward == pytest.approx(max(velocity - 0.1 * np.sum(action**2), 0.0))
        seen_clip |= reward == 0.0
    assert seen_clip  # random actions make the max(., 0) bite


def test_walker_reward_is_eq16_with_forward_velocity():
    env = make("walker")
    env.reset(seed=0)
    x0 = env.data.qpos[0]
    _, reward, _, _, info = env.step(np.zeros(6))
    velocity = (env.data.qpos[0] - x0) / env.dt
    expected = 1.0 + velocity - 0.1 * abs(env.data.qpos[2])
    assert reward == pytest.approx(expected)
    assert info["reward_forward"] == pytest.approx(velocity)


def test_humanoid_reward_is_eq17():
    env = make("humanoid")
    env.reset(seed=0)
    action = np.full(17, 0.3)
    _, reward, _, _, info = env.step(action)
    contact = min(5e-7 * np.sum(env.data.cfrc_ext**2), 10.0)
    expected = 1.25 * info["x_velocity"] - 0.1 * np.sum(action**2) - contact + 5.0
    assert reward == pytest.approx(expected)


@pytest.mark.parametrize("robot", ["walker", "humanoid"])
@pytest.mark.parametrize("bound", ["low", "high"])
def test_unhealthy_robot_terminates_with_scaled_heights(robot, bound):
    """Torso heights halfway between a stock limit and the scaled limit: healthy or not
    depending on whether the limits are scaled, and the opposite way for small and tall."""
    env = make(robot)
    env.reset(seed=0, options={"design": getattr(env.design_space, bound)})
    s = env.height_scale
    assert s < 0.7 if bound == "low" else s > 1.4
    # Without contacts a step moves the torso by under 1 mm, even with the legs in the floor.
    env.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    low, high = HEALTHY_Z[robot]
    # Between low and s low the robot is healthy iff s < 1; between high and s high iff s > 1.
    for z, healthy in ((0.5 * (low + s * low), s < 1), (0.5 * (high + s * high), s > 1)):
        qpos = env.init_qpos.copy()
        qpos[env.root_z_qpos] = z
        env.set_state(qpos, np.zeros(env.model.nv))
        _, _, terminated, _, _ = env.step(np.zeros(env.action_space.shape))
        assert terminated != healthy, f"torso at {z:.3f} m, height scale {s:.3f}"


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_unstable_simulation_ends_the_episode_without_raising(robot):
    env = make(robot)
    env.reset(seed=0)
    env.data.qvel[:] = 1e30
    obs, reward, terminated, _, info = env.step(np.zeros(env.action_space.shape))
    assert info["unstable"] and terminated
    assert np.all(np.isfinite(obs)) and reward == 0.0


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_rgb_render_frames_designs(robot):
    env = make(robot, render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    small = env.render()
    assert small.shape == (120, 160, 3) and small.dtype == np.uint8
    env.reset(seed=0, options={"design": env.design_space.high})
    big = env.render()
    assert big.std() > 5  # not a blank frame
    assert np.abs(big.astype(int) - small.astype(int)).mean() > 1  # the body looks different
    env.close()


def test_human_render_drives_mujocos_passive_viewer(monkeypatch):
    launched = []

    class FakeViewer:  # mujoco.viewer.Handle's interface, without a window
        def __init__(self, model, data, **_):
            self.model, self.data, self.syncs, self.closed = model, data, 0, False
            self.cam = mujoco.MjvCamera()
            launched.append(self)

        def lock(self):
            return contextlib.nullcontext()

        def sync(self):
            self.syncs += 1

        def close(self):
            self.closed = True

    monkeypatch.setattr(mujoco.viewer, "launch_passive", FakeViewer)
    env = make("walker", render_mode="human")
    env.reset(seed=0)
    env.step(np.zeros(6))
    (viewer,) = launched
    assert viewer.syncs == 2 and viewer.model is env.model and viewer.data is env.data
    assert viewer.cam.type == mujoco.mjtCamera.mjCAMERA_TRACKING and viewer.cam.trackbodyid == 1
    env.reset(seed=0, options={"design": env.design_space.high})  # a new model: a new viewer
    assert viewer.closed and len(launched) == 2 and launched[1].model is env.model
    env.close()
    assert launched[1].closed


def test_example_robot_plugs_in():
    import hopper_robot

    env = gym.make("cosil/Hopper-v0")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0, options={"design": [0.6, 0.3]})
    assert obs[-2:].tolist() == [0.6, 0.3]
    assert env.unwrapped.observation_structure == {"qpos": 5, "qvel": 6, "design": 2}
    _, _, _, _, info = env.step(env.action_space.sample())
    assert info["features"].shape == (4,)
    assert hopper_robot.HopperEnv.robot in cosil.envs.ROBOTS
