"""Unitree Go1 quadruped with adaptable calves and abduction range (paper Appendix F, Eq. 19).

Model: the project's own MJCF, built with ``mujoco.MjSpec`` from primitive shapes in
:mod:`cosil.envs.go1_model`, reproducing MuJoCo Menagerie's ``unitree_go1/go1.xml`` (Copyright
Unitree Robotics, BSD-3-Clause licence) kinematics, masses, inertias, joint ranges, damping,
armature, friction losses, contact parameters and torque limits. No Menagerie file is used. The
12 joints are torque controlled (the paper's force control): an action in [-1, 1]^12 is the
fraction of each joint's torque limit (23.7 N m abduction and hip, 35.55 N m knee).

Design xi (5): the calf (knee to foot centre) lengths of FR, FL, RR, RL in [0.04, 0.4] m and
the abduction range r in [0.01, 0.8] rad, shared by the four abduction joints (range [-r, r]).
Menagerie's stock range, 0.863 rad, lies outside the paper's box, so the default design is the
stock calves with r = 0.8, the nearest value in the box; ``build_go1_spec`` in ``go1_model``
still builds the exact stock model (r = 0.863). A calf change stretches the calf along its axis:
foot, capsules, centre of mass and inertia move together (see ``go1_model``); the design box is
the paper's absolute box, not multiples of the default (another ``design_bounds`` is refused).

Start pose: Menagerie's ``home`` keyframe joints (0, 0.9, -1.8) per leg, trunk level, trunk
height chosen so the lowest foot sphere is ``start_clearance`` (1 mm) above the floor: the robot
starts on its feet for every design and lands within one physics step. Reset noise (uniform,
``reset_noise_scale``) is added to the 12 joint angles (clipped to their ranges) and the 18
velocities; the trunk height is then placed again, so noisy legs never start in the floor.

h_init ("the height of the robot when standing", Appendix F) is the trunk height of this start
pose without noise, computed for the current design when it is set: the authors' code likewise
read the height of the robot resting on its feet at the start of the episode. Zero torque does
not stand (a torque-controlled Go1 folds), so no settled height would be a better measure; held
by Menagerie's position servos the stock robot settles 2.8 cm lower, at 0.261 m (soft feet and
servo compliance), well inside the 0.1 m of the top height bonus.

Eq. (19), read as the authors' code computes it (the printed formula has one ``)`` too many):

    forward = (0.5 + [h > h_init - 0.2] + 0.25 [h > h_init - 0.1] + [h > 0.25 h_init])
              * (3.0 dx+ / dt + 0.1)
    upright = -0.05 (|alpha_y|^2 + |alpha_x|) - 0.5 [|alpha_y| > 1.0]
    control = -0.001 ||a||_2

with dx+ = max(x_t - x_{t-1}, 0) of the trunk origin, alpha_x the trunk's roll and alpha_y its
pitch (Z-Y-X Euler angles of the trunk quaternion, in rad). The height factor multiplies the
whole velocity term, bias included, so a standing robot earns 2.75 x 0.1 per step and a crouching
one less. ``upright`` is the paper's; the authors' code had -0.05 ((1 + |alpha_y|)^2 + |alpha_x|
- 1), which adds -0.1 |alpha_y|. Episodes end when |alpha_x| > 1.8 or h <= h_init - 0.25
(at most 600 steps, from the registration). The authors' model differed (planar-like root, 1 ms
RK4 steps, 10 per action); this one keeps Menagerie's 2 ms steps and acts every 5 (dt = 0.01 s,
the authors' control period).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from cosil.envs import go1_model as g1
from cosil.envs.base import PAPER_DESIGN_BOUNDS, CoDesignEnv, Marker, SpecKey
from cosil.envs.camera import View
from cosil.envs.observation import ObsPart
from cosil.envs.start_states import set_entries

#: The paper's design box (Appendix F): four calf lengths (m), then the abduction range (rad).
DESIGN_LOW = (0.04, 0.04, 0.04, 0.04, 0.01)
DESIGN_HIGH = (0.4, 0.4, 0.4, 0.4, 0.8)

#: Eq. (19)'s height bonuses: (scale, offset, bonus) adds ``bonus`` when h > scale h_init + offset.
HEIGHT_BONUSES = ((1.0, -0.2, 1.0), (1.0, -0.1, 0.25), (0.25, 0.0, 1.0))


def roll_pitch(quat: NDArray[np.float64]) -> tuple[float, float]:
    """Roll (about x) and pitch (about y) of a (w, x, y, z) quaternion, Z-Y-X Euler angles."""
    w, x, y, z = np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    return float(roll), float(pitch)


@dataclass(frozen=True)
class Go1StartObs:
    """Go1's start observation moved to a design, exactly: the trunk stays level (no noise on
    its orientation), the joints keep their noise (each abduction clipped to the new range
    [-r, r]: noise below r never clips), and the trunk height puts the lowest foot sphere
    ``clearance`` above the floor, by the legs' forward kinematics (see ``_reset_state``)."""

    clearance: float

    def __call__(self, xp: Any, obs: Any, old: Any, new: Any) -> Any:
        shape = np.broadcast_shapes(obs.shape[:-1], old.shape[:-1], new.shape[:-1])
        obs = xp.broadcast_to(obs, shape + obs.shape[-1:])
        new = xp.broadcast_to(new, shape + new.shape[-1:])
        joints = obs[..., 5:17].reshape(shape + (4, 3))  # per leg: abduction, hip, knee
        r = new[..., 4:5]
        abduction = xp.clip(joints[..., 0], -r, r)
        feet = self.foot_heights(xp, abduction, joints[..., 1], joints[..., 2], new[..., :4])
        obs = set_entries(xp, obs, 0, self.clearance - xp.min(feet, axis=-1))
        return set_entries(xp, obs, np.arange(5, 17, 3), abduction)

    @staticmethod
    def foot_heights(xp: Any, abduction: Any, hip: Any, knee: Any, calf: Any) -> Any:
        """Each foot centre's height below the trunk origin (level trunk), per leg."""
        side = np.asarray([g1.LEG_SIGNS[leg][1] for leg in g1.LEGS], np.float32)
        ux = -calf * xp.sin(knee)  # the foot in the thigh frame: x, then z
        uz = -g1.THIGH_LENGTH - calf * xp.cos(knee)
        wz = -ux * xp.sin(hip) + uz * xp.cos(hip)  # in the hip frame (y is the thigh offset)
        return xp.sin(abduction) * side * g1.THIGH_Y + xp.cos(abduction) * wz


class Go1Env(CoDesignEnv):
    """``cosil/Go1-v0``.

    ============================  =================  ===========================================
    parameter                     default            meaning
    ============================  =================  ===========================================
    ``forward_reward_weight``     3.0                Eq. (19)'s weight of dx+ / dt
    ``forward_bias``              0.1                Eq. (19)'s "+ 0.1" in the velocity term
    ``height_bonus_base``         0.5                Eq. (19)'s "0.5 +" of the height factor
    ``height_bonuses``            ``HEIGHT_BONUSES``  (scale, offset, bonus) per height indicator
    ``upright_weight``            0.05               weight of pitch^2 + abs(roll)
    ``pitch_limit``               1.0                abs(pitch) above which the penalty applies
    ``pitch_penalty``             0.5                the penalty
    ``ctrl_cost_weight``          1e-3               weight of the action's L2 norm (not squared)
    ``roll_limit``                1.8                terminate when abs(roll) exceeds it (rad)
    ``fall_depth``                0.25               terminate when h <= h_init - fall_depth (m)
    ``terminate_when_unhealthy``  True               end the episode on a fall
    ``start_clearance``           1e-3               lowest foot above the floor at the start (m)
    ``reset_noise_scale``         1e-2               uniform noise on joint angles and velocities
    ``design_bounds``             ``(0.2, 2.0)``     the paper's: here Appendix F's box; no other
    ============================  =================  ===========================================

    Observation (40 numbers; ``observation_structure`` ``{"qpos": 17, "qvel": 18, "design":
    5}``): ``qpos[2:]`` and ``qvel`` as Gymnasium's Ant, then the design. Legs in the order FR,
    FL, RR, RL; per leg the abduction (``hip``), hip (``thigh``) and knee (``calf``) joints:

    =======  ===========================================================  ======
    index    observation                                                  unit
    =======  ===========================================================  ======
    0        trunk height h                                               m
    1-4      trunk orientation quaternion w, x, y, z                      unitless
    5-16     joint angles, per leg abduction, hip, knee                   rad
    17-19    trunk linear velocity, world frame                           m/s
    20-22    trunk angular velocity, trunk frame                          rad/s
    23-34    joint angular velocities (order of 5-16)                     rad/s
    35-38    design xi: calf lengths FR, FL, RR, RL                       m
    39       design xi: abduction range r                                 rad
    =======  ===========================================================  ======

    Reward (Eq. 19, see the module) = the sum of its terms in ``info``:

    ====================  ===============================================================
    ``info`` key          value
    ====================  ===============================================================
    ``reward_forward``    ``height_factor * (forward_reward_weight * dx+ / dt +
                          forward_bias)``
    ``reward_upright``    ``-upright_weight * (pitch**2 + abs(roll)) - pitch_penalty *
                          [abs(pitch) > pitch_limit]``
    ``reward_ctrl``       ``-ctrl_cost_weight * norm(action)``
    ====================  ===============================================================

    ``info`` also holds ``height`` (h), ``h_init``, ``roll``, ``pitch`` (rad),
    ``height_factor`` and ``x_velocity`` (dx / dt of the trunk, m/s). The episode terminates
    when abs(roll) > ``roll_limit`` or h <= h_init - ``fall_depth``.

    Markers: ``foot`` (foot-sphere centres, paper default) and ``knee``, relative to the leg's
    hip (abduction joint origin), divided by the leg length 0.213 + calf, in the trunk's heading
    frame: 6 numbers per marker, 24 for the feet.
    """

    robot = "go1"
    design_names = ("FR_calf", "FL_calf", "RR_calf", "RL_calf", "abduction_range")
    # The base compiles this design first: the stock calves with the in-box abduction range.
    stock_design = (g1.CALF_LENGTH,) * 4 + (DESIGN_HIGH[4],)
    frame_skip_default = 5
    marker_kinds = ("foot", "knee")
    root_z_qpos = 2
    planar = False
    view = View(azimuth=135.0, elevation=-20.0, fill=0.65)

    def __init__(
        self,
        *,
        design: NDArray[np.floating] | None = None,
        forward_reward_weight: float = 3.0,
        forward_bias: float = 0.1,
        height_bonus_base: float = 0.5,
        height_bonuses: tuple[tuple[float, float, float], ...] = HEIGHT_BONUSES,
        upright_weight: float = 0.05,
        pitch_limit: float = 1.0,
        pitch_penalty: float = 0.5,
        ctrl_cost_weight: float = 1e-3,
        roll_limit: float = 1.8,
        fall_depth: float = 0.25,
        terminate_when_unhealthy: bool = True,
        start_clearance: float = 1e-3,
        reset_noise_scale: float = 1e-2,
        design_bounds: tuple[float, float] = PAPER_DESIGN_BOUNDS,
        **kwargs: Any,
    ) -> None:
        if tuple(design_bounds) != PAPER_DESIGN_BOUNDS:
            raise ValueError(
                f"go1: design_bounds={design_bounds!r} is not allowed; Go1's design box is "
                f"Appendix F's absolute box, low {DESIGN_LOW}, high {DESIGN_HIGH}"
            )
        for name, value in (("start_clearance", start_clearance), ("fall_depth", fall_depth)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"go1: {name}={value!r} must be a finite number >= 0")
        if not (np.isfinite(roll_limit) and roll_limit > 0):
            raise ValueError(f"go1: roll_limit={roll_limit!r} must be a positive angle (rad)")
        self._forward_reward_weight = forward_reward_weight
        self._forward_bias = forward_bias
        self._height_bonus_base = height_bonus_base
        self._height_bonuses = tuple(tuple(map(float, b)) for b in height_bonuses)
        self._upright_weight = upright_weight
        self._pitch_limit = pitch_limit
        self._pitch_penalty = pitch_penalty
        self._ctrl_cost_weight = ctrl_cost_weight
        self._roll_limit = roll_limit
        self._fall_depth = fall_depth
        self._terminate_when_unhealthy = terminate_when_unhealthy
        self._start_clearance = start_clearance
        super().__init__(design=design, reset_noise_scale=reset_noise_scale, **kwargs)

    def _design_box(self, stock: NDArray[np.float64], low: float, high: float) -> spaces.Box:
        """Appendix F's absolute box (not multiples of the stock design)."""
        return spaces.Box(np.array(DESIGN_LOW), np.array(DESIGN_HIGH), dtype=np.float64)

    # ------------------------------------------------------------------------- model hooks
    def _load_spec(self) -> mujoco.MjSpec:
        stock = self.stock_design
        return g1.build_go1_spec(stock[:4], stock[4])

    def _geometry(self, design: NDArray[np.float64]) -> dict[SpecKey, NDArray[np.float64]]:
        out: dict[SpecKey, NDArray[np.float64]] = {}
        for leg, calf in zip(g1.LEGS, design[:4], strict=True):
            for (kind, suffix, attr), value in g1.calf_attributes(float(calf)).items():
                out[kind, f"{leg}_{suffix}", attr] = value
            out["joint", f"{leg}_hip_joint", "range"] = np.array([-design[4], design[4]])
        return out

    def _compile(self, design: NDArray[np.float64]) -> None:
        super()._compile(design)
        self._foot_sites = [self.model.site(f"{leg}_foot").id for leg in g1.LEGS]
        self._joint_range = self.model.jnt_range[1:].copy()  # the 12 hinges (0 is the root)
        # The start pose: Menagerie's home joints, lowest geom start_clearance above the floor.
        self.init_qpos[:] = g1.home_qpos(0.0)
        self.init_qpos[2] = self._start_clearance - self._lowest_point()
        self._h_init = float(self.init_qpos[2])

    def set_design(self, design: Any) -> None:
        super().set_design(design)  # its clearance shift is ~0: _compile placed the robot
        self._h_init = float(self.init_qpos[2])

    @property
    def h_init(self) -> float:
        """Eq. (19)'s standing height h_init of the current design (start pose, no noise)."""
        return self._h_init

    def _markers(self) -> list[Marker]:
        return [
            Marker(kind, f"{leg}_{kind}", f"{leg}_hip", leg)
            for kind in ("foot", "knee")
            for leg in g1.LEGS
        ]

    def _limb_lengths(self, design: NDArray[np.float64]) -> dict[str, float]:
        return {leg: g1.THIGH_LENGTH + float(c) for leg, c in zip(g1.LEGS, design[:4], strict=True)}

    # ---------------------------------------------------------------------- episode hooks
    obs_parts = (ObsPart("qpos", 2), ObsPart("qvel"))  # all but the trunk's x, y

    def _reset_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        noise = self._reset_noise_scale
        qpos = self.init_qpos.copy()
        qpos[7:] += self.np_random.uniform(-noise, noise, size=12)
        qpos[7:] = np.clip(qpos[7:], self._joint_range[:, 0], self._joint_range[:, 1])
        qvel = self.init_qvel + self.np_random.uniform(-noise, noise, size=self.model.nv)
        # Re-place the trunk: in the home pose the feet are the lowest geoms (tested).
        feet = self._posed(qpos).site_xpos[self._foot_sites, 2]
        qpos[2] += self._start_clearance - (float(np.min(feet)) - g1.FOOT_RADIUS)
        return qpos, qvel

    def start_obs_rule(self) -> Go1StartObs:
        """Exact: the start height is the legs' forward kinematics (:class:`Go1StartObs`)."""
        return Go1StartObs(self._start_clearance + g1.FOOT_RADIUS)

    def _reward(
        self, action: NDArray[np.float64], x_before: float
    ) -> tuple[float, dict[str, float], bool]:
        h = float(self.data.qpos[2])
        roll, pitch = roll_pitch(self.data.qpos[3:7])
        dx = self._x_position() - x_before
        # Eq. (19)
        height_factor = self._height_bonus_base + sum(
            bonus * float(h > scale * self._h_init + offset)
            for scale, offset, bonus in self._height_bonuses
        )
        forward = height_factor * (
            self._forward_reward_weight * max(dx, 0.0) / self.dt + self._forward_bias
        )
        upright = -self._upright_weight * (pitch**2 + abs(roll)) - self._pitch_penalty * float(
            abs(pitch) > self._pitch_limit
        )
        control = -self._ctrl_cost_weight * float(np.linalg.norm(action))
        fallen = abs(roll) > self._roll_limit or h <= self._h_init - self._fall_depth
        terms = {
            "x_velocity": dx / self.dt,
            "height": h,
            "h_init": self._h_init,
            "roll": roll,
            "pitch": pitch,
            "height_factor": height_factor,
            "reward_forward": forward,
            "reward_upright": upright,
            "reward_ctrl": control,
        }
        return forward + upright + control, terms, self._terminate_when_unhealthy and fallen
