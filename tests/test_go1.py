"""Go1: Menagerie's numbers at the stock design, consistent calf edits, standing starts, Eq. (19),
termination, markers, rendering and design validation."""

import itertools
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from cosil.envs import register_robot
from cosil.envs.go1 import Go1Env
from cosil.envs.go1_model import build_go1_spec

register_robot("go1", "cosil/Go1-v0", "cosil.envs.go1:Go1Env", 600)

LEGS = ("FR", "FL", "RR", "RL")
SIGN = {"FR": (1, -1), "FL": (1, 1), "RR": (-1, -1), "RL": (-1, 1)}
HOME = (0.0, 0.9, -1.8)
CORNERS = list(itertools.product(*[(0.04, 0.4)] * 4, (0.01, 0.8)))


def quat_normalised(q):
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q)


def floor_clearance(model: mujoco.MjModel, qpos: np.ndarray) -> float:
    """Distance between the floor and the nearest robot geom at ``qpos``, by MuJoCo's own
    collision functions (independent of the env's bound, which placed the robot)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    (floor,) = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    robot = np.flatnonzero(model.geom_bodyid > 0)
    return min(mujoco.mj_geomDistance(model, data, int(floor), int(g), 1.0, None) for g in robot)


@pytest.fixture(scope="module")
def env():
    e = Go1Env()
    yield e
    e.close()


def test_stock_model_has_menagerie_numbers():
    """Menagerie's numbers (docs/go1.md) one by one, at calf 0.213 and abduction range 0.863."""
    m = build_go1_spec((0.213,) * 4, 0.863).compile()
    assert (m.nq, m.nv, m.nu) == (19, 18, 12)
    assert m.opt.timestep == 0.002 and m.opt.impratio == 100.0
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    np.testing.assert_allclose(m.body_mass.sum(), 12.743448, atol=1e-12)

    trunk = m.body("trunk")
    np.testing.assert_allclose(trunk.pos, [0, 0, 0.445])
    np.testing.assert_allclose(trunk.mass, [5.204])
    np.testing.assert_allclose(trunk.ipos, [0.0223, 0.002, -0.0005])
    np.testing.assert_allclose(trunk.inertia, [0.0716565, 0.0630105, 0.0168101])
    np.testing.assert_allclose(
        trunk.iquat, quat_normalised([-0.00342088, 0.705204, 0.000106698, 0.708996]), atol=1e-12
    )
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    for leg in LEGS:
        sx, sy = SIGN[leg]
        hip, thigh, calf = m.body(f"{leg}_hip"), m.body(f"{leg}_thigh"), m.body(f"{leg}_calf")
        np.testing.assert_allclose(hip.pos, [sx * 0.1881, sy * 0.04675, 0])
        np.testing.assert_allclose(hip.mass, [0.68])
        np.testing.assert_allclose(hip.ipos, [-sx * 0.0049166, -sy * 0.00762615, -8.865e-5])
        np.testing.assert_allclose(hip.inertia, [0.000734064, 0.000468438, 0.000398719])
        np.testing.assert_allclose(thigh.pos, [0, sy * 0.08, 0])
        np.testing.assert_allclose(thigh.mass, [1.009])
        np.testing.assert_allclose(thigh.ipos, [-0.00304722, -sy * 0.019315, -0.0305004])
        np.testing.assert_allclose(thigh.inertia, [0.00478717, 0.00460903, 0.000709268])
        np.testing.assert_allclose(calf.pos, [0, 0, -0.213])
        np.testing.assert_allclose(calf.mass, [0.195862])
        np.testing.assert_allclose(calf.ipos, [0.00429862, 0.000976676, -0.146197])
        np.testing.assert_allclose(calf.inertia, [0.00149767, 0.00148468, 3.58427e-05])

        abd, hipj, knee = (m.joint(f"{leg}_{j}_joint") for j in ("hip", "thigh", "calf"))
        np.testing.assert_allclose(abd.axis, [1, 0, 0])
        np.testing.assert_allclose(hipj.axis, [0, 1, 0])
        np.testing.assert_allclose(knee.axis, [0, 1, 0])
        np.testing.assert_allclose(abd.range, [-0.863, 0.863])
        np.testing.assert_allclose(hipj.range, [-0.686, 4.501])
        np.testing.assert_allclose(knee.range, [-2.818, -0.888])
        for j, damping in ((abd, 1.0), (hipj, 2.0), (knee, 2.0)):
            dof = m.jnt_dofadr[j.id]
            assert m.dof_damping[dof] == damping
            assert m.dof_armature[dof] == 0.01 and m.dof_frictionloss[dof] == 0.2

        foot = m.geom(f"{leg}_foot")
        assert foot.type == mujoco.mjtGeom.mjGEOM_SPHERE and foot.condim == 6
        np.testing.assert_allclose(foot.size[0], 0.023)
        np.testing.assert_allclose(foot.pos, [0, 0, -0.213])
        np.testing.assert_allclose(foot.friction, [0.8, 0.02, 0.01])
        np.testing.assert_allclose(m.geom(f"{leg}_calf1").size[0], 0.01)
        np.testing.assert_allclose(m.geom(f"{leg}_thigh1").size[0], 0.015)
        # calf capsules: knee -> (0.02, 0, -0.13) -> (0, 0, -0.2), centres and half-lengths
        np.testing.assert_allclose(m.geom(f"{leg}_calf1").pos, [0.01, 0, -0.065])
        np.testing.assert_allclose(m.geom(f"{leg}_calf2").pos, [0.01, 0, -0.165])
        np.testing.assert_allclose(m.geom(f"{leg}_calf2").size[1], np.hypot(0.02, 0.07) / 2)

        gears = [m.actuator(f"{leg}_{j}").gear[0] for j in ("hip", "thigh", "calf")]
        np.testing.assert_allclose(gears, [23.7, 23.7, 35.55])
        assert m.actuator(f"{leg}_calf").trnid[0] == knee.id
    np.testing.assert_allclose(m.actuator_ctrlrange, np.tile([-1.0, 1.0], (12, 1)))
    assert np.all(m.actuator_biastype == mujoco.mjtBias.mjBIAS_NONE)  # torque, not servo
    np.testing.assert_allclose(m.geom("trunk").size, [0.125, 0.04, 0.057])
    np.testing.assert_allclose(m.geom("trunk_left").size[:2], [0.058, 0.125])


def test_stock_robot_settles_like_menagerie_under_its_position_servos():
    """Menagerie's kp=100 servos (emulated through the torque motors) hold the home pose: the
    trunk settles near Menagerie's 0.265 (this model and a mesh-less Menagerie go1.xml: 0.261)."""
    m = build_go1_spec((0.213,) * 4, 0.863).compile()
    d = mujoco.MjData(m)
    target = np.tile(HOME, 4)
    d.qpos[:] = [0, 0, 0.27, 1, 0, 0, 0, *target]
    for _ in range(500):
        tau = np.clip(100.0 * (target - d.qpos[7:]), -m.actuator_gear[:, 0], m.actuator_gear[:, 0])
        d.ctrl[:] = tau / m.actuator_gear[:, 0]
        mujoco.mj_step(m, d)
    assert abs(d.qpos[2] - 0.265) < 0.006
    assert np.linalg.norm(d.qvel) < 0.05


def test_default_design_is_the_stock_model_but_the_in_box_abduction_range(env):
    stock = build_go1_spec((0.213,) * 4, 0.863).compile()
    m = env.model
    np.testing.assert_array_equal(env.default_design, [0.213] * 4 + [0.8])
    np.testing.assert_array_equal(env.design_space.low, [0.04] * 4 + [0.01])
    np.testing.assert_array_equal(env.design_space.high, [0.4] * 4 + [0.8])
    for field in ("body_mass", "body_pos", "body_ipos", "body_inertia", "body_iquat"):
        np.testing.assert_array_equal(getattr(m, field), getattr(stock, field), err_msg=field)
    for field in ("geom_size", "geom_pos", "dof_damping", "actuator_gear"):
        np.testing.assert_array_equal(getattr(m, field), getattr(stock, field), err_msg=field)
    abduction = [m.joint(f"{leg}_hip_joint").id for leg in LEGS]
    others = np.setdiff1d(np.arange(1, 13), abduction)
    np.testing.assert_array_equal(m.jnt_range[abduction], np.tile([-0.8, 0.8], (4, 1)))
    np.testing.assert_array_equal(m.jnt_range[others], stock.jnt_range[others])


def test_check_env_and_gym_make():
    check_env(Go1Env(), skip_render_check=True)
    e = gym.make("cosil/Go1-v0")
    assert e.spec.max_episode_steps == 600
    assert e.action_space.shape == (12,)
    np.testing.assert_array_equal(e.action_space.low, -1.0)
    np.testing.assert_array_equal(e.action_space.high, 1.0)
    obs, _ = e.reset(seed=0)
    assert obs.shape == (40,) == e.observation_space.shape
    e.close()


def test_observation_is_ant_like_state_then_design():
    e = Go1Env(design=[0.1, 0.2, 0.3, 0.4, 0.5])
    e.reset(seed=3)
    obs, *_ = e.step(e.action_space.sample())
    np.testing.assert_array_equal(obs[:17], e.data.qpos[2:])
    np.testing.assert_array_equal(obs[17:35], e.data.qvel)
    np.testing.assert_array_equal(obs[35:], [0.1, 0.2, 0.3, 0.4, 0.5])


def test_a_calf_edit_moves_foot_capsules_com_and_inertia_of_that_leg_only(env):
    env.set_design([0.4, 0.213, 0.1, 0.213, 0.3])
    m = env.model
    for leg, c in zip(LEGS, (0.4, 0.213, 0.1, 0.213), strict=True):
        k = c / 0.213
        np.testing.assert_allclose(m.geom(f"{leg}_foot").pos, [0, 0, -c], atol=1e-15)
        np.testing.assert_allclose(m.site(f"{leg}_foot").pos, [0, 0, -c], atol=1e-15)
        # capsule ends: (0, 0, 0) -> (0.02, 0, -0.13 k) -> (0, 0, -0.2 k)
        np.testing.assert_allclose(m.geom(f"{leg}_calf1").pos, [0.01, 0, -0.065 * k], atol=1e-15)
        np.testing.assert_allclose(m.geom(f"{leg}_calf2").pos, [0.01, 0, -0.165 * k], atol=1e-15)
        np.testing.assert_allclose(
            m.geom(f"{leg}_calf2").size[1], np.hypot(0.02, 0.07 * k) / 2, rtol=1e-12
        )
        calf = m.body(f"{leg}_calf")
        np.testing.assert_allclose(calf.mass, [0.195862])
        np.testing.assert_allclose(calf.ipos, [0.00429862, 0.000976676, -0.146197 * k], rtol=1e-12)
        i1, i2, i3 = 0.00149767, 0.00148468, 3.58427e-05
        s_axial = (i1 + i2 - i3) / 2
        grow = (k * k - 1) * s_axial
        np.testing.assert_allclose(calf.inertia, [i1 + grow, i2 + grow, i3], rtol=1e-12)
        np.testing.assert_allclose(m.joint(f"{leg}_hip_joint").range, [-0.3, 0.3])
    # the long calf's transverse moments grow about as k^2, the axial one stays
    k = 0.4 / 0.213
    ratio = m.body("FR_calf").inertia / np.array([0.00149767, 0.00148468, 3.58427e-05])
    assert abs(ratio[0] / k**2 - 1) < 0.02 and abs(ratio[1] / k**2 - 1) < 0.02
    assert ratio[2] == 1.0
    np.testing.assert_allclose(m.body_mass.sum(), 12.743448, atol=1e-12)
    # in the start pose each foot is its calf length from its knee
    env.reset(seed=0)
    d = env._posed(env.init_qpos)
    for leg, c in zip(LEGS, (0.4, 0.213, 0.1, 0.213), strict=True):
        knee = d.site_xpos[m.site(f"{leg}_knee").id]
        foot = d.site_xpos[m.site(f"{leg}_foot").id]
        np.testing.assert_allclose(np.linalg.norm(foot - knee), c, rtol=1e-12)
    env.set_design(env.default_design)


@pytest.mark.parametrize("abduction", [0.01, 0.8])
def test_corner_designs_stand_then_survive_zero_and_random_torques(abduction):
    e = Go1Env()
    e.action_space.seed(0)
    for corner in (c for c in CORNERS if c[4] == abduction):
        e.set_design(corner)
        obs, _ = e.reset(seed=1)
        m, d = e.model, e.data
        calves = np.array(corner[:4])
        # the start is on the feet: the lowest geom is a foot sphere 1 mm above the floor
        np.testing.assert_allclose(floor_clearance(e.model, e.init_qpos), 1e-3, atol=1e-12)
        feet = d.site_xpos[[m.site(f"{leg}_foot").id for leg in LEGS], 2] - 0.023
        assert abs(feet.min() - 1e-3) < 1e-9  # noise-placed reset, feet only
        # the longest leg touches, trunk height = hip height above it
        expected = 0.023 + 1e-3 + (0.213 + calves.max()) * np.cos(0.9)
        np.testing.assert_allclose(e.h_init, expected, rtol=1e-9)
        # noise may tilt the legs, not put them into the floor
        assert d.ncon == 0
        for t in range(200):  # 1 s of zero torque, then 1 s of random torques (dt = 0.01 s)
            a = np.zeros(12) if t < 100 else e.action_space.sample()
            obs, r, _, _, info = e.step(a)
            assert not info["unstable"], (corner, t)
            assert np.all(np.isfinite(obs)) and np.isfinite(r)
            assert np.all(np.isfinite(info["features"]))
        # it really stood on the floor: it never sank through it
        assert d.qpos[2] > 0.04
    e.close()


def test_mixed_calves_start_on_their_longest_leg():
    e = Go1Env(design=[0.04, 0.4, 0.1, 0.3, 0.5], reset_noise_scale=0.0)
    e.reset(seed=0)
    feet = e.data.site_xpos[[e.model.site(f"{leg}_foot").id for leg in LEGS], 2] - 0.023
    np.testing.assert_allclose(feet[1], 1e-3, atol=1e-12)
    assert np.all(feet[[0, 2, 3]] > 0.05)


def test_abduction_range_limits_the_abduction_joints():
    for r in (0.01, 0.8):
        e = Go1Env(design=[0.213] * 4 + [r], reset_noise_scale=0.0)
        e.reset(seed=0)
        a = np.zeros(12)
        a[0::3] = 1.0  # full abduction torque on every leg
        for _ in range(50):
            e.step(a)
        abd = e.data.qpos[7::3]
        assert np.all(abd < r + 0.02) and np.all(abd > 0.5 * r)  # soft limit, reached


def test_reward_is_eq19():
    e = Go1Env(design=[0.3, 0.3, 0.3, 0.3, 0.4])
    e.reset(seed=5)
    e.action_space.seed(5)
    for _ in range(60):
        x0 = e.data.qpos[0]
        a = e.action_space.sample()
        _, r, term, _, info = e.step(a)
        d = e.data
        # roll, pitch from the rotation matrix (independent of the env's quaternion formula);
        # d.xmat is from before the last integration, so build it from qpos
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, d.qpos[3:7] / np.linalg.norm(d.qpos[3:7]))
        rot = rot.reshape(3, 3)
        roll = np.arctan2(rot[2, 1], rot[2, 2])
        pitch = -np.arcsin(rot[2, 0])
        h, hi = d.qpos[2], e.h_init
        factor = 0.5 + (h > hi - 0.2) + 0.25 * (h > hi - 0.1) + (h > 0.25 * hi)
        forward = factor * (3.0 * max(d.qpos[0] - x0, 0.0) / 0.01 + 0.1)
        upright = -0.05 * (pitch**2 + abs(roll)) - 0.5 * (abs(pitch) > 1.0)
        control = -0.001 * np.linalg.norm(a.astype(np.float64))
        np.testing.assert_allclose(info["roll"], roll, atol=1e-9)
        np.testing.assert_allclose(info["pitch"], pitch, atol=1e-9)
        np.testing.assert_allclose(info["reward_forward"], forward, rtol=1e-12)
        np.testing.assert_allclose(info["reward_upright"], upright, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(info["reward_ctrl"], control, rtol=1e-12)
        np.testing.assert_allclose(r, forward + upright + control, rtol=1e-9)
        assert term == (abs(roll) > 1.8 or h <= hi - 0.25)
        if term:
            break
    # a standing, still robot earns the full height factor times the bias
    e.reset(seed=0)
    _, r, *_, info = e.step(np.zeros(12))
    assert info["height_factor"] == 2.75
    assert abs(info["reward_forward"] - 2.75 * (0.1 + 3.0 * max(info["x_velocity"], 0))) < 1e-12


def test_pitched_up_robot_pays_the_pitch_penalty():
    e = Go1Env(reset_noise_scale=0.0)
    e.reset(seed=0)
    qpos, qvel = e.data.qpos.copy(), e.data.qvel.copy()
    qpos[3:7] = [np.cos(0.6), 0, np.sin(0.6), 0]  # pitch 1.2 rad, nose down
    qpos[2] = 0.6
    e.set_state(qpos, qvel)
    _, _, term, _, info = e.step(np.zeros(12))
    assert info["pitch"] > 1.0 and not term
    assert info["reward_upright"] < -0.5


def test_tipped_over_robot_terminates():
    e = Go1Env(reset_noise_scale=0.0)
    e.reset(seed=0)
    for _ in range(5):  # upright and standing: healthy
        assert not e.step(np.zeros(12))[2]
    qpos, qvel = e.data.qpos.copy(), np.zeros(e.model.nv)
    qpos[3:7] = [np.cos(np.pi / 2), np.sin(np.pi / 2), 0, 0]  # on its back
    qpos[2] = 0.2
    e.set_state(qpos, qvel)
    _, _, term, _, info = e.step(np.zeros(12))
    assert term and abs(info["roll"]) > 1.8
    # pushed over: a 0.2 s, 30 N m roll torque on the trunk, then no help; it falls within 1 s
    e.reset(seed=0)
    e.data.xfrc_applied[1, 3] = 30.0
    for t in range(100):
        if t == 20:
            e.data.xfrc_applied[1, 3] = 0.0
        _, _, term, _, info = e.step(np.zeros(12))
        if term:
            break
    assert term and abs(info["roll"]) > 1.8 and info["height"] > e.h_init - 0.25
    # without termination the same state only reports it
    e = Go1Env(reset_noise_scale=0.0, terminate_when_unhealthy=False)
    e.reset(seed=0)
    e.set_state(qpos, np.zeros(e.model.nv))
    assert not e.step(np.zeros(12))[2]


def test_a_robot_lower_than_h_init_minus_fall_depth_terminates():
    e = Go1Env(design=[0.4] * 4 + [0.8], reset_noise_scale=0.0)
    e.reset(seed=0)
    qpos = e.data.qpos.copy()
    qpos[7:] = np.tile([0.0, 1.6, -2.7], 4)  # crouched: feet tucked under the trunk
    qpos[2] = e.h_init - 0.26
    e.set_state(qpos, np.zeros(e.model.nv))
    assert e.data.qpos[2] > 0.1  # above the floor, legs folded
    _, _, term, _, info = e.step(np.zeros(12))
    assert term and info["height"] <= e.h_init - 0.25 and abs(info["roll"]) < 1.8


def test_h_init_follows_the_legs(env):
    heights = []
    for c in (0.04, 0.213, 0.4):
        env.set_design([c] * 4 + [0.5])
        heights.append(env.h_init)
        np.testing.assert_allclose(env.init_qpos[2], env.h_init)
    np.testing.assert_allclose(np.diff(heights), np.diff([0.04, 0.213, 0.4]) * np.cos(0.9))
    env.set_design(env.default_design)


def test_foot_markers_are_hip_relative_length_normalised_in_heading_frame():
    calves = np.array([0.1, 0.2, 0.3, 0.4])
    e = Go1Env(design=[*calves, 0.5], reset_noise_scale=0.0, markers=("foot", "knee"))
    _, info = e.reset(seed=0)
    assert e.feature_dim == 48
    phi = info["features"].reshape(8, 6)
    s, c = np.sin(0.9), np.cos(0.9)
    for i, leg in enumerate(LEGS):
        length = 0.213 + calves[i]
        y = SIGN[leg][1] * 0.08
        foot = np.array([(calves[i] - 0.213) * s, y, -length * c]) / length
        knee = np.array([-0.213 * s, y, -0.213 * c]) / length
        np.testing.assert_allclose(phi[i, :3], foot, atol=1e-12)
        np.testing.assert_allclose(phi[4 + i, :3], knee, atol=1e-12)
        np.testing.assert_allclose(phi[i, 3:], 0.0, atol=1e-12)  # at rest
    # a yawed, moved, moving robot has the same features in its heading frame
    qpos, qvel = e.data.qpos.copy(), e.data.qvel.copy()
    qvel[:] = np.linspace(-0.5, 0.5, e.model.nv)
    e.set_state(qpos, qvel)
    before = e.marker_features()
    yaw = 1.1
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    qpos[:2] += [3.0, -2.0]
    qpos[3:7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
    qvel[:3] = rot @ qvel[:3]  # the free joint's linear velocity is in the world frame
    e.set_state(qpos, qvel)
    np.testing.assert_allclose(e.marker_features(), before, atol=1e-12)
    assert Go1Env().feature_dim == 24  # the paper's default: the feet


def test_bad_designs_and_settings_raise(env):
    for bad, match in [
        ([0.2] * 4, "has 5 values"),
        (
            [0.2, 0.2, 0.2, np.nan, 0.5],
            r"design\[3\] \(RL_calf\) is nan; allowed: a number in its bounds \[",
        ),
        ([0.03, 0.2, 0.2, 0.2, 0.5], r"design\[0\] \(FR_calf\) = 0.03 is outside"),
        ([0.2, 0.41, 0.2, 0.2, 0.5], r"design\[1\] \(FL_calf\) = 0.41 is outside"),
        ([0.2] * 4 + [0.863], r"design\[4\] \(abduction_range\) = 0.863 is outside"),
        ([0.2] * 4 + [0.0], r"abduction_range"),
    ]:
        with pytest.raises(ValueError, match=match):
            env.set_design(bad)
        with pytest.raises(ValueError, match=match):
            Go1Env(design=bad)
    with pytest.raises(ValueError, match="design_bounds"):
        Go1Env(design_bounds=(0.5, 2.0))
    with pytest.raises(ValueError, match="markers"):
        Go1Env(markers=("hand",))
    with pytest.raises(ValueError, match="calf_lengths"):
        build_go1_spec((0.2, 0.2, 0.2))
    # the extreme corners are allowed; a changed design must be reset before stepping
    env.set_design([0.04] * 4 + [0.01])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(12))
    env.reset(options={"design": [0.4] * 4 + [0.8]})
    np.testing.assert_array_equal(env.design, [0.4] * 4 + [0.8])
    env.step(np.zeros(12))
    env.set_design(env.default_design)


def test_renders_a_nonempty_frame():
    e = Go1Env(render_mode="rgb_array", width=96, height=96, design=[0.4] * 4 + [0.8])
    e.reset(seed=0)
    try:
        frame = e.render()
    except RuntimeError as exc:  # no GL on this machine
        pytest.skip(str(exc))
    assert frame.shape == (96, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not a blank image: floor checker and robot
    e.close()
