"""Walker2d with adaptable torso and leg lengths (paper Appendix C.2, Eq. 16).

Design xi (4), both legs alike: torso, thigh, leg and foot full lengths, stock ``.4 .45 .5 .2``
(the paper prints .6 for the torso, which matches no length of the stock model; .4 is the stock
torso capsule). The hips sit at the torso's bottom, each segment hangs from the end of the one
above, and the foot stretches forward from the ankle.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from cosil.envs.assets import stock_spec
from cosil.envs.base import CoDesignEnv, Marker, SpecKey
from cosil.envs.camera import View
from cosil.envs.observation import ObsPart
from cosil.envs.start_states import RootHeightShift, root_height_rule

# (thigh body, leg body, foot body) per side; geoms are named "<body>_geom".
_SIDES = {"right": ("thigh", "leg", "foot"), "left": ("thigh_left", "leg_left", "foot_left")}
_ANKLE_HEIGHT = 0.1  # ankle above the foot body's origin, fixed by the stock model


class WalkerEnv(CoDesignEnv):
    """``cosil/Walker-v0``.

    =========================  ==============  ===============================================
    parameter                  default         meaning
    =========================  ==============  ===============================================
    ``forward_reward_weight``  1.0             weight of the forward velocity
    ``healthy_reward``         1.0             the "1 +" of Eq. (16)
    ``angle_cost_weight``      0.1             weight of the torso angle |alpha|
    ``alive_height``           0.5             Eq. (16)'s torso-height threshold (stock scale)
    ``healthy_z_range``        (0.8, 2.0)      stock Walker2d-v5 torso height range
    ``healthy_angle_range``    (-1.0, 1.0)     stock Walker2d-v5 torso angle range
    ``terminate_when_unhealthy`` True          end the episode when unhealthy
    ``reset_noise_scale``      5e-3            stock Walker2d-v5 reset noise
    =========================  ==============  ===============================================

    Observation (21 numbers; ``observation_structure`` ``{"qpos": 8, "qvel": 9, "design": 4}``),
    the stock Walker2d-v5 observation followed by the design:

    =======  ===========================================================  ======
    index    observation                                                  unit
    =======  ===========================================================  ======
    0        ``rootz``: torso height z                                    m
    1        ``rooty``: torso angle alpha                                 rad
    2-7      joint angles thigh, leg, foot, then the left leg's           rad
    8-9      torso velocity along x and z, clipped to [-10, 10]           m/s
    10       torso angular velocity, clipped to [-10, 10]                 rad/s
    11-16    joint angular velocities (order of 2-7), clipped             rad/s
    17-20    design xi: torso, thigh, leg and foot lengths                m
    =======  ===========================================================  ======

    Reward (Eq. 16) = the sum of its terms in ``info``, with x_velocity = d(rootx)/dt, s the
    height scale (``height_scale``) and alive = [z > ``alive_height`` s]:

    ====================  ========================================================
    ``info`` key          value
    ====================  ========================================================
    ``reward_forward``    ``alive * forward_reward_weight * x_velocity``
    ``reward_survive``    ``alive * healthy_reward``
    ``reward_angle``      ``-angle_cost_weight * abs(alpha)``
    ====================  ========================================================

    Unhealthy (terminates): z outside ``healthy_z_range`` s, or alpha outside
    ``healthy_angle_range``. Heights are given at the stock scale and multiplied by s, the
    design's standing height over the stock standing height. Markers: ``foot`` (foot centres),
    ``knee``; base: the hips.
    """

    robot = "walker"
    design_names = ("torso", "thigh", "leg", "foot")
    stock_design = (0.4, 0.45, 0.5, 0.2)
    frame_skip_default = 4
    marker_kinds = ("foot", "knee")
    root_z_qpos = 1
    planar = True
    view = View(elevation=-10.0)

    def __init__(
        self,
        *,
        forward_reward_weight: float = 1.0,
        healthy_reward: float = 1.0,
        angle_cost_weight: float = 0.1,
        alive_height: float = 0.5,
        healthy_z_range: tuple[float, float] = (0.8, 2.0),
        healthy_angle_range: tuple[float, float] = (-1.0, 1.0),
        terminate_when_unhealthy: bool = True,
        reset_noise_scale: float = 5e-3,
        **kwargs,
    ) -> None:
        self._forward_reward_weight = forward_reward_weight
        self._healthy_reward = healthy_reward
        self._angle_cost_weight = angle_cost_weight
        self._alive_height = alive_height
        self._healthy_z_range = healthy_z_range
        self._healthy_angle_range = healthy_angle_range
        self._terminate_when_unhealthy = terminate_when_unhealthy
        super().__init__(reset_noise_scale=reset_noise_scale, **kwargs)

    def _load_spec(self) -> mujoco.MjSpec:
        spec = stock_spec("walker2d_v5.xml")
        for side, (thigh, leg, foot) in _SIDES.items():
            spec.body(thigh).add_site(name=f"{side}_base", pos=[0, 0, 0])
            spec.body(leg).add_site(name=f"{side}_knee", pos=[0, 0, 0.25])
            spec.body(foot).add_site(name=f"{side}_foot", pos=[-0.1, 0, _ANKLE_HEIGHT])
        return spec

    def _geometry(self, design: NDArray[np.float64]) -> dict[SpecKey, NDArray[np.float64]]:
        torso, thigh_len, leg_len, foot_len = design
        out: dict[SpecKey, NDArray[np.float64]] = {
            ("geom", "torso_geom", "size"): np.array([0.05, torso / 2, 0.0]),
        }
        for side, (thigh, leg, foot) in _SIDES.items():
            out["body", thigh, "pos"] = np.array([0.0, 0.0, -torso / 2])
            out["geom", f"{thigh}_geom", "pos"] = np.array([0.0, 0.0, -thigh_len / 2])
            out["geom", f"{thigh}_geom", "size"] = np.array([0.05, thigh_len / 2, 0.0])
            out["body", leg, "pos"] = np.array([0.0, 0.0, -(thigh_len + leg_len / 2)])
            out["joint", f"{leg}_joint", "pos"] = np.array([0.0, 0.0, leg_len / 2])
            out["site", f"{side}_knee", "pos"] = np.array([0.0, 0.0, leg_len / 2])
            out["geom", f"{leg}_geom", "size"] = np.array([0.04, leg_len / 2, 0.0])
            out["body", foot, "pos"] = np.array([foot_len, 0.0, -(leg_len / 2 + _ANKLE_HEIGHT)])
            out["joint", f"{foot}_joint", "pos"] = np.array([-foot_len, 0.0, _ANKLE_HEIGHT])
            out["geom", f"{foot}_geom", "pos"] = np.array([-foot_len / 2, 0.0, _ANKLE_HEIGHT])
            out["geom", f"{foot}_geom", "size"] = np.array([0.06, foot_len / 2, 0.0])
            out["site", f"{side}_foot", "pos"] = np.array([-foot_len / 2, 0.0, _ANKLE_HEIGHT])
        return out

    def _markers(self) -> list[Marker]:
        return [
            Marker(kind, f"{side}_{kind}", f"{side}_base", "leg")
            for kind in ("foot", "knee")
            for side in _SIDES
        ]

    def _limb_lengths(self, design: NDArray[np.float64]) -> dict[str, float]:
        return {"leg": float(design[1] + design[2])}  # hip to ankle

    obs_parts = (ObsPart("qpos", 1), ObsPart("qvel", clip=10.0))  # Walker2d-v5 clips at 10

    def _reset_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        noise = self._reset_noise_scale
        qpos = self.init_qpos + self.np_random.uniform(-noise, noise, size=self.model.nq)
        qvel = self.init_qvel + self.np_random.uniform(-noise, noise, size=self.model.nv)
        return qpos, qvel

    def start_obs_rule(self) -> RootHeightShift:
        """Only the start height (observation 0) depends on the design: exact."""
        return root_height_rule(self, height_index=0)

    def _reward(
        self, action: NDArray[np.float64], x_before: float
    ) -> tuple[float, dict[str, float], bool]:
        z, angle = self.data.qpos[1:3]
        scale = self.height_scale
        min_z, max_z = self._healthy_z_range
        min_a, max_a = self._healthy_angle_range
        healthy = min_z * scale < z < max_z * scale and min_a < angle < max_a
        # Eq. (16), with forward velocity (the printed x_t - x_t+1 rewards walking backwards).
        x_velocity = (self._x_position() - x_before) / self.dt
        alive = float(z > self._alive_height * scale)
        forward = alive * self._forward_reward_weight * x_velocity
        survive = alive * self._healthy_reward
        angle_cost = self._angle_cost_weight * abs(float(angle))
        terms = {
            "x_velocity": x_velocity,
            "reward_forward": forward,
            "reward_survive": survive,
            "reward_angle": -angle_cost,
        }
        terminated = self._terminate_when_unhealthy and not healthy
        return forward + survive - angle_cost, terms, terminated
