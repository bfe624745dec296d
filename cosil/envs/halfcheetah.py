"""HalfCheetah with adaptable leg-segment lengths (paper Appendix C.1, Eq. 15).

Design xi (6): the capsule half-lengths of bthigh, bshin, bfoot, fthigh, fshin, ffoot, stock
``.145 .15 .094 .133 .106 .07``. Each segment is scaled about its joint by s = xi / stock: the
geom's position and half-length and the child body's position (as Luck et al. 2019 did). The
stock compiler setting ``settotalmass="14"`` keeps every design at 14 kg, as the authors did.
"""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np
from numpy.typing import NDArray

from cosil.envs.assets import stock_spec
from cosil.envs.base import CoDesignEnv, Marker, SpecKey
from cosil.envs.camera import View
from cosil.envs.observation import ObsPart
from cosil.envs.start_states import RootHeightShift, root_height_rule

# (segment geom/body name, child body or None) per leg, proximal to distal.
_LEGS = {
    "back": (("bthigh", "bshin"), ("bshin", "bfoot"), ("bfoot", None)),
    "front": (("fthigh", "fshin"), ("fshin", "ffoot"), ("ffoot", None)),
}


class HalfCheetahEnv(CoDesignEnv):
    """``cosil/HalfCheetah-v0``.

    =========================  =======  ====================================================
    parameter                  default  meaning
    =========================  =======  ====================================================
    ``forward_reward_weight``  1.0      weight of the forward velocity (authors' code: 1.25)
    ``ctrl_cost_weight``       0.1      weight of the squared action norm
    ``clip_at_zero``           True     Eq. (15)'s max(., 0)
    ``reset_noise_scale``      0.1      stock HalfCheetah-v5 reset noise
    =========================  =======  ====================================================

    Observation (23 numbers; ``observation_structure`` ``{"qpos": 8, "qvel": 9, "design": 6}``),
    the stock HalfCheetah-v5 observation followed by the design:

    =======  ===========================================================  ======
    index    observation                                                  unit
    =======  ===========================================================  ======
    0        ``rootz``: torso height above its stock 0.7 m                m
    1        ``rooty``: torso pitch                                       rad
    2-7      joint angles bthigh, bshin, bfoot, fthigh, fshin, ffoot      rad
    8-9      torso velocity along x (``rootx``) and z (``rootz``)         m/s
    10       torso pitch rate                                             rad/s
    11-16    joint angular velocities, in the order of 2-7                rad/s
    17-22    design xi: half-lengths of bthigh ... ffoot                  m
    =======  ===========================================================  ======

    Reward (Eq. 15) and its terms in ``info``, with x_velocity = d(rootx)/dt:

    ====================  ========================================================
    ``info`` key          value
    ====================  ========================================================
    ``reward_forward``    ``forward_reward_weight * x_velocity``
    ``reward_ctrl``       ``-ctrl_cost_weight * sum(action**2)``
    reward                ``max(reward_forward + reward_ctrl, 0)`` (without the max
                          when ``clip_at_zero`` is False: the stock reward)
    ====================  ========================================================

    Episodes never terminate. Markers: ``foot`` (the toe end of each foot capsule), ``knee``
    (each shin joint); the base of each leg is its thigh joint and the normalising length the
    leg's total segment length.
    """

    robot = "halfcheetah"
    design_names = ("bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot")
    stock_design = (0.145, 0.15, 0.094, 0.133, 0.106, 0.07)
    frame_skip_default = 5
    marker_kinds = ("foot", "knee")
    root_z_qpos = 1
    planar = True
    view = View(elevation=-10.0)
    total_mass = 14.0

    _tips: ClassVar[dict[str, NDArray[np.float64]]]

    def __init__(
        self,
        *,
        forward_reward_weight: float = 1.0,
        ctrl_cost_weight: float = 0.1,
        clip_at_zero: bool = True,
        reset_noise_scale: float = 0.1,
        **kwargs,
    ) -> None:
        self._forward_reward_weight = forward_reward_weight
        self._ctrl_cost_weight = ctrl_cost_weight
        self._clip_at_zero = clip_at_zero
        super().__init__(reset_noise_scale=reset_noise_scale, **kwargs)

    def _load_spec(self) -> mujoco.MjSpec:
        spec = stock_spec("half_cheetah.xml")
        spec.compiler.settotalmass = -1  # deprecated in the compiler: applied on the model
        model = spec.compile()
        self._tips = {}
        for leg, segments in _LEGS.items():
            thigh, shin, foot = (name for name, _ in segments)
            geom = model.geom(foot)
            axis = np.zeros(9)
            mujoco.mju_quat2Mat(axis, geom.quat)
            ends = [geom.pos + sign * geom.size[1] * axis.reshape(3, 3)[:, 2] for sign in (1, -1)]
            self._tips[foot] = max(ends, key=np.linalg.norm)  # the toe: farther from the ankle
            spec.body(thigh).add_site(name=f"{leg}_base", pos=[0, 0, 0])
            spec.body(shin).add_site(name=f"{leg}_knee", pos=[0, 0, 0])
            spec.body(foot).add_site(name=f"{leg}_foot", pos=self._tips[foot])
        self._stock_pos = {
            name: np.array(spec.geom(name).pos) for segs in _LEGS.values() for name, _ in segs
        }
        self._stock_body = {
            child: np.array(spec.body(child).pos)
            for segs in _LEGS.values()
            for _, child in segs
            if child
        }
        return spec

    def _geometry(self, design: NDArray[np.float64]) -> dict[SpecKey, NDArray[np.float64]]:
        scale = design / np.asarray(self.stock_design)
        out: dict[SpecKey, NDArray[np.float64]] = {}
        i = 0
        for leg, segments in _LEGS.items():
            for name, child in segments:
                s = scale[i]
                out["geom", name, "pos"] = self._stock_pos[name] * s
                out["geom", name, "size"] = np.array([0.046, design[i], 0.0])
                if child:
                    out["body", child, "pos"] = self._stock_body[child] * s
                else:
                    out["site", f"{leg}_foot", "pos"] = self._tips[name] * s
                i += 1
        return out

    def _markers(self) -> list[Marker]:
        return [
            Marker(kind, f"{leg}_{kind}", f"{leg}_base", leg)
            for kind in ("foot", "knee")
            for leg in _LEGS
        ]

    def _limb_lengths(self, design: NDArray[np.float64]) -> dict[str, float]:
        return {"back": 2 * float(design[:3].sum()), "front": 2 * float(design[3:].sum())}

    obs_parts = (ObsPart("qpos", 1), ObsPart("qvel"))  # all but rootx, then every velocity

    def _reset_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        noise = self._reset_noise_scale
        qpos = self.init_qpos + self.np_random.uniform(-noise, noise, size=self.model.nq)
        qvel = self.init_qvel + noise * self.np_random.standard_normal(self.model.nv)
        return qpos, qvel

    def start_obs_rule(self) -> RootHeightShift:
        """Only the start height (observation 0) depends on the design: exact."""
        return root_height_rule(self, height_index=0)

    def _reward(
        self, action: NDArray[np.float64], x_before: float
    ) -> tuple[float, dict[str, float], bool]:
        # Eq. (15): max(dx/dt - 0.1 |a|^2, 0); |a|^2 read as the squared L2 norm (stock cost).
        x_velocity = (self._x_position() - x_before) / self.dt
        forward = self._forward_reward_weight * x_velocity
        ctrl = self._ctrl_cost_weight * float(np.sum(np.square(action)))
        reward = forward - ctrl
        if self._clip_at_zero:
            reward = max(reward, 0.0)
        terms = {"x_velocity": x_velocity, "reward_forward": forward, "reward_ctrl": -ctrl}
        return reward, terms, False
