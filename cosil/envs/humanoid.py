"""Humanoid with adaptable limb lengths, left and right alike (paper Appendix C.3, Eq. 17).

Design xi (4): thigh, shin, upper-arm and lower-arm lengths, stock ``.34 .3 .16 .16`` (the
vertical extent of the thigh and shin capsules, the per-axis extent of the arm capsules). Each
segment is scaled about its proximal joint by s = xi / stock: its capsule's ``fromto``, the
child body's position, the knee's offset and the foot or hand sphere's position (radii stay), so
a uniformly scaled limb is an exactly similar limb.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from cosil.envs.assets import stock_spec
from cosil.envs.base import CoDesignEnv, Marker, SpecKey
from cosil.envs.camera import View
from cosil.envs.observation import ObsPart
from cosil.envs.start_states import RootHeightShift, fitted_entries, root_height_rule

# Per design parameter and side: (capsule geom, [(element kind, name) moved with its end]).
_SEGMENTS = {
    "thigh": {
        s: (f"{s}_thigh1", [("body", f"{s}_shin"), ("joint", f"{s}_knee")])
        for s in ("right", "left")
    },
    "shin": {
        s: (f"{s}_shin1", [("body", f"{s}_foot"), ("geom", f"{s}_foot"), ("site", f"{s}_foot")])
        for s in ("right", "left")
    },
    "upper_arm": {s: (f"{s}_uarm1", [("body", f"{s}_lower_arm")]) for s in ("right", "left")},
    "lower_arm": {
        s: (f"{s}_larm", [("geom", f"{s}_hand"), ("site", f"{s}_hand")]) for s in ("right", "left")
    },
}


class HumanoidEnv(CoDesignEnv):
    """``cosil/Humanoid-v0``.

    ==========================  ============  ==============================================
    parameter                   default       meaning
    ==========================  ============  ==============================================
    ``forward_reward_weight``   1.25          weight of the centre-of-mass forward velocity
    ``ctrl_cost_weight``        0.1           weight of the squared action norm
    ``contact_cost_weight``     5e-7          weight of the squared external contact forces
    ``contact_cost_max``        10.0          the contact cost's cap
    ``healthy_reward``          5.0           reward for staying healthy
    ``healthy_z_range``         (1.0, 2.0)    stock torso height range (stock scale)
    ``terminate_when_unhealthy`` True         end the episode when unhealthy
    ``reset_noise_scale``       1e-2          stock Humanoid-v5 reset noise
    ==========================  ============  ==============================================

    Observation (352 numbers), the stock Humanoid-v5 observation followed by the design;
    ``observation_structure`` gives the sizes of the rows below. Per-body rows cover the 13
    bodies torso ... left_lower_arm (not the world), each with MuJoCo's centre-of-mass-based
    quantities:

    =========  =====================================================  =====================
    index      observation (``observation_structure`` key)            unit
    =========  =====================================================  =====================
    0          torso height z (``qpos``)                              m
    1-4        torso orientation quaternion w, x, y, z                unitless
    5-21       17 hinge angles: abdomen z, y, x; right hip x, z, y,   rad
               knee; left hip x, z, y, knee; right shoulder1,
               shoulder2, elbow; left shoulder1, shoulder2, elbow
    22-24      torso linear velocity, world frame (``qvel``)          m/s
    25-27      torso angular velocity, torso frame                    rad/s
    28-44      hinge angular velocities (order of 5-21)               rad/s
    45-174     ``cinert``: per body, 6 inertia entries, 3 mass x      kg m^2, kg m, kg
               centre offset, mass
    175-252    ``cvel``: per body, angular then linear velocity       rad/s, m/s
    253-269    ``qfrc_actuator``: actuator force at each hinge        N m
    270-347    ``cfrc_ext``: per body, external torque then force     N m, N
    348-351    design xi (``design``): thigh, shin, upper-arm and      m
               lower-arm lengths
    =========  =====================================================  =====================

    Reward (Eq. 17) = the sum of its terms in ``info``, with x_velocity the forward velocity of
    the centre of mass and s the height scale (``height_scale``):

    ====================  ===============================================================
    ``info`` key          value
    ====================  ===============================================================
    ``reward_forward``    ``forward_reward_weight * x_velocity``
    ``reward_ctrl``       ``-ctrl_cost_weight * sum(action**2)``
    ``reward_contact``    ``-min(contact_cost_weight * sum(cfrc_ext**2), contact_cost_max)``
    ``reward_survive``    ``healthy_reward`` while healthy, else 0
    ====================  ===============================================================

    Healthy: the torso height z inside ``healthy_z_range`` s, s the design's standing height
    over the stock one; unhealthy terminates. Markers: ``foot``, ``hand`` (paper default for
    Humanoid: both), ``knee``; bases are the hips and shoulders; features are in the torso's
    heading frame.
    """

    robot = "humanoid"
    design_names = ("thigh", "shin", "upper_arm", "lower_arm")
    stock_design = (0.34, 0.3, 0.16, 0.16)
    frame_skip_default = 5
    marker_kinds = ("foot", "hand", "knee")
    root_z_qpos = 2
    planar = False
    view = View(azimuth=135.0, elevation=-15.0, fill=0.68)

    def __init__(
        self,
        *,
        forward_reward_weight: float = 1.25,
        ctrl_cost_weight: float = 0.1,
        contact_cost_weight: float = 5e-7,
        contact_cost_max: float = 10.0,
        healthy_reward: float = 5.0,
        healthy_z_range: tuple[float, float] = (1.0, 2.0),
        terminate_when_unhealthy: bool = True,
        reset_noise_scale: float = 1e-2,
        **kwargs,
    ) -> None:
        self._forward_reward_weight = forward_reward_weight
        self._ctrl_cost_weight = ctrl_cost_weight
        self._contact_cost_weight = contact_cost_weight
        self._contact_cost_max = contact_cost_max
        self._healthy_reward = healthy_reward
        self._healthy_z_range = healthy_z_range
        self._terminate_when_unhealthy = terminate_when_unhealthy
        super().__init__(reset_noise_scale=reset_noise_scale, **kwargs)

    def _load_spec(self) -> mujoco.MjSpec:
        spec = stock_spec("humanoid.xml")
        for side in ("right", "left"):
            spec.body(f"{side}_thigh").add_site(name=f"{side}_hip", pos=[0, 0, 0])
            spec.body(f"{side}_shin").add_site(name=f"{side}_knee", pos=[0, 0, 0])
            foot = spec.geom(f"{side}_foot").pos
            spec.body(f"{side}_foot").add_site(name=f"{side}_foot", pos=foot)
            spec.body(f"{side}_upper_arm").add_site(name=f"{side}_shoulder", pos=[0, 0, 0])
            spec.body(f"{side}_lower_arm").add_site(
                name=f"{side}_hand", pos=spec.geom(f"{side}_hand").pos
            )
        self._stock = {
            (kind, name): np.array(getattr(spec, kind)(name).pos)
            for geom, moved in self._capsules()
            for kind, name in moved
        }
        self._stock_fromto = {g: np.array(spec.geom(g).fromto) for g, _ in self._capsules()}
        return spec

    @staticmethod
    def _capsules() -> list[tuple[str, list[tuple[str, str]]]]:
        return [pair for seg in _SEGMENTS.values() for pair in seg.values()]

    def _geometry(self, design: NDArray[np.float64]) -> dict[SpecKey, NDArray[np.float64]]:
        out: dict[SpecKey, NDArray[np.float64]] = {}
        scale = design / np.asarray(self.stock_design)
        for s, seg in zip(scale, _SEGMENTS.values(), strict=True):
            for geom, moved in seg.values():
                out["geom", geom, "fromto"] = self._stock_fromto[geom] * s
                for kind, name in moved:
                    out[kind, name, "pos"] = self._stock[kind, name] * s
        return out

    def _markers(self) -> list[Marker]:
        markers = []
        for side in ("right", "left"):
            markers.append(Marker("foot", f"{side}_foot", f"{side}_hip", "leg"))
            markers.append(Marker("knee", f"{side}_knee", f"{side}_hip", "leg"))
            markers.append(Marker("hand", f"{side}_hand", f"{side}_shoulder", "arm"))
        return markers

    def _limb_lengths(self, design: NDArray[np.float64]) -> dict[str, float]:
        # The arm numbers are per-axis extents of diagonal capsules: sqrt(3) x per limb length.
        return {"leg": float(design[0] + design[1]), "arm": float(np.sqrt(3) * design[2:].sum())}

    # Humanoid-v5's: the world body's entries left out of the per-body rows.
    obs_parts = (
        ObsPart("qpos", 2),
        ObsPart("qvel"),
        ObsPart("cinert", 1),
        ObsPart("cvel", 1),
        ObsPart("qfrc_actuator", 6),
        ObsPart("cfrc_ext", 1),
    )

    def _x_position(self) -> float:
        mass = np.expand_dims(self.model.body_mass, axis=1)  # as Humanoid-v5's mass_center
        return float((np.sum(mass * self.data.xipos, axis=0) / np.sum(mass))[0])

    def _reset_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        noise = self._reset_noise_scale
        qpos = self.init_qpos + self.np_random.uniform(-noise, noise, size=self.model.nq)
        qvel = self.init_qvel + self.np_random.uniform(-noise, noise, size=self.model.nv)
        return qpos, qvel

    def start_obs_rule(self) -> RootHeightShift:
        """Exact but for two parts. The start height (observation 0), ``qpos``, ``qvel``,
        ``qfrc_actuator`` and ``cfrc_ext`` (0 at every start) are exact. ``cinert`` has no
        closed form the optimiser compiles: the recorded entries are moved by a cubic in the
        design fitted over 128 noise-free starts (error on 64 others about 4e-3); with the
        reset noise, whose effect on them depends on the design, the moved entries are off by
        0.03 on average and up to 0.1 against real resets (values up to 9; the recorded ones,
        unmoved, by 2.7 and 5.5). ``cvel`` is taken as recorded: at a start it is the reset
        noise's velocity (up to 0.015), which the design changes by up to 6e-3."""
        parts = np.cumsum([0, *self.observation_structure.values()])
        start = list(self.observation_structure).index("cinert")
        cinert = np.arange(parts[start], parts[start + 1])
        return root_height_rule(self, height_index=0, fitted=fitted_entries(self, cinert))

    def _reward(
        self, action: NDArray[np.float64], x_before: float
    ) -> tuple[float, dict[str, float], bool]:
        min_z, max_z = self._healthy_z_range
        scale = self.height_scale
        healthy = min_z * scale < self.data.qpos[2] < max_z * scale
        # Eq. (17) with the centre-of-mass velocity (as the stock reward the paper's follows).
        x_velocity = (self._x_position() - x_before) / self.dt
        forward = self._forward_reward_weight * x_velocity
        ctrl = self._ctrl_cost_weight * float(np.sum(np.square(action)))
        contact = self._contact_cost_weight * float(np.sum(np.square(self.data.cfrc_ext)))
        contact = min(contact, self._contact_cost_max)
        survive = self._healthy_reward * float(healthy)
        terms = {
            "x_velocity": x_velocity,
            "reward_forward": forward,
            "reward_ctrl": -ctrl,
            "reward_contact": -contact,
            "reward_survive": survive,
        }
        terminated = self._terminate_when_unhealthy and not healthy
        return forward - ctrl - contact + survive, terms, terminated
