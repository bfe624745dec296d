"""The shared base of every design-parameterised robot (paper Sec. 2, 3.2, Appendix C).

A robot is one small module that subclasses :class:`CoDesignEnv` and supplies

* ``robot``, ``design_names``, ``stock_design``, ``frame_skip_default`` and ``root_z_qpos``;
* ``_load_spec()``: the stock model as a :class:`mujoco.MjSpec`, with its marker sites added;
* ``_geometry(design)``: every spec attribute the design touches, as a formula of the design
  (at ``stock_design`` exactly the model's numbers: checked);
* optionally ``_design_box(stock, low, high)``: an absolute design box instead of
  ``design_bounds`` times the stock design (Go1's; other ``design_bounds`` are then refused);
* ``_markers()`` and ``_limb_lengths(design)``: the marker sites of phi(s) (Sec. 3.2);
* ``_robot_obs()`` and ``_obs_structure()`` (its parts' sizes, as Gymnasium v5 names them);
* ``_reset_state()``, ``_x_position()`` and ``_reward(...)``.

The base turns these into a ``gymnasium.Env`` (with the MuJoCo helpers of
:mod:`cosil.envs.simulation`): it validates designs, edits and compiles the spec (never through
XML), keeps the stock clearance above the floor, scales healthy heights, appends the design to
the observation, reports reward terms and marker features in ``info``, flags unstable
simulations and renders offscreen with a camera that frames any design.

Exactness: each edited attribute is written as ``stock + (f(design) - f(default))``, so at the
default design every number is the stock number bit for bit and trajectories equal Gymnasium's.
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol

import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from cosil.envs import design_checks as checks
from cosil.envs.camera import Framing, View, reference
from cosil.envs.features import Marker, marker_features
from cosil.envs.observation import ObsPart, observe
from cosil.envs.simulation import (
    MujocoSimEnv,
    RenderingUnavailable,
    geom_lowest_points,
    lowest_point,
)

__all__ = ["PAPER_DESIGN_BOUNDS", "CoDesignEnv", "Marker", "RenderingUnavailable", "SpecKey"]

#: Appendix C's design box, as multiples of the stock design: every robot's default.
PAPER_DESIGN_BOUNDS = (0.2, 2.0)

#: ``(element kind, element name, attribute)``, e.g. ``("geom", "bthigh", "size")``.
SpecKey = tuple[str, str, str]

# MuJoCo's instability warnings: it resets the state itself when one fires.
_UNSTABLE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)


class StartObsRule(Protocol):
    """How a start observation depends on the design (:mod:`cosil.envs.start_states`):
    ``rule(xp, obs, old, new)`` is ``obs``, recorded under design ``old``, moved to ``new``."""

    def __call__(self, xp: Any, obs: Any, old: Any, new: Any) -> Any: ...


class CoDesignEnv(MujocoSimEnv):
    """A MuJoCo robot whose body is given by a design vector xi.

    Common keyword parameters (robots add their reward weights):

    ====================  ==============  ==================================================
    parameter             default         meaning
    ====================  ==============  ==================================================
    ``design``            stock design    the initial design xi
    ``markers``           ``("foot",)``   marker sets of phi(s) (Sec. 3.2, Appendix D)
    ``design_bounds``     ``(0.2, 2.0)``  box of xi as multiples of the stock design (App. C),
                                          unless the robot's ``_design_box`` is absolute
    ``reset_noise_scale`` robot's stock   the stock Gymnasium reset noise
    ``render_mode``       ``None``        ``"rgb_array"`` renders offscreen (EGL/OSMesa)
    ``width, height``     480, 480        rendered frame size
    ====================  ==============  ==================================================

    The observation is the robot's state followed by the design; ``observation_structure``
    gives the size of each part in order (``"design"`` last; unlike Gymnasium v5's, no
    ``"skipped_qpos"``, so the sizes add up to the observation size). ``info`` of ``step()``:

    ==================  ==========================================================================
    key                 value
    ==================  ==========================================================================
    ``reward_*``        the reward's terms (see each robot; the four add ``x_velocity``, the forward
                        velocity their reward uses, m/s: a robot of yours returns what it likes)
    ``x_position``      the forward position after the step (m)
    ``features``        phi(s), the marker features (``feature_dim`` numbers; not in the obs)
    ``design``          the current design xi
    ``unstable``        True when the simulation diverged: the step then ends the episode, reward 0
    ==================  ==========================================================================

    ``reset()``'s ``info`` holds ``features`` and ``design``.
    """

    robot: ClassVar[str]
    design_names: ClassVar[tuple[str, ...]]
    stock_design: ClassVar[tuple[float, ...]]
    frame_skip_default: ClassVar[int]
    marker_kinds: ClassVar[tuple[str, ...]] = ("foot",)
    #: qpos index of the root's height (slide joint or free joint z).
    root_z_qpos: ClassVar[int]
    #: True for robots moving in the x-z plane: features use (x, z) only.
    planar: ClassVar[bool] = True
    #: Where the camera sees the robot from (its distance is fitted to the stock design).
    view: ClassVar[View] = View()
    #: Total mass every design is rescaled to (None: masses follow the geometry).
    total_mass: ClassVar[float | None] = None

    def __init__(
        self,
        *,
        design: NDArray[np.floating] | None = None,
        markers: tuple[str, ...] = ("foot",),
        design_bounds: tuple[float, float] = PAPER_DESIGN_BOUNDS,
        reset_noise_scale: float,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
    ) -> None:
        checks.check_options(self.robot, self.marker_kinds, markers, design_bounds)
        super().__init__(
            frame_skip=self.frame_skip_default, render_mode=render_mode, width=width, height=height
        )
        stock = np.asarray(self.stock_design, dtype=np.float64)
        self.default_design = stock.copy()
        # Its length, its box (low <= high, holding it) and bounds an absolute box ignores.
        self.design_space = checks.design_space(self, stock, design_bounds, PAPER_DESIGN_BOUNDS)
        self.marker_set = tuple(markers)
        self._reset_noise_scale = reset_noise_scale

        self._spec = self._load_spec()
        self._default_geometry = self._geometry(stock)
        self._stock_values = {k: self._read(k) for k in self._default_geometry}
        # Designs are written as model + (f(design) - f(stock)): f(stock) must be the model.
        checks.check_stock_geometry(type(self).__name__, self._stock_values, self._default_geometry)
        self._stock_sizes = {
            k: self._spec.geom(k[1]).size.copy() for k in self._default_geometry if k[2] == "fromto"
        }
        checks.check_marker_sites(type(self).__name__, ms := self._markers(), self._spec.sites)
        self._markers_used = [m for m in ms if m.kind in self.marker_set]

        self.design = stock.copy()
        if not hasattr(self, "root_z_qpos"):
            raise ValueError(f"{type(self).__name__}: set root_z_qpos (the root height's qpos)")
        self._compile(stock)
        checks.check_limbs(type(self).__name__, self._markers_used, self._limbs)
        self._stock_clearance = self._lowest_point()
        self._stock_height = self._standing_height()
        # The camera is fitted to the default design (on first use: most envs never render).
        self._view_ref = reference(self.model, self._posed(self.init_qpos))
        self._framing: Framing | None = None
        if design is not None:
            self.set_design(design)
        self._needs_reset = False

        self.action_space = self._action_box()
        #: Sizes of the observation's parts, in order (as Gymnasium v5's, without skipped qpos).
        self.observation_structure = {**self._obs_structure(), "design": stock.size}
        n_obs = self._robot_obs().size + stock.size
        checks.check_obs_size(self.robot, self.observation_structure, n_obs)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float64)
        self.metadata = {**self.metadata, "render_fps": int(np.round(1.0 / self.dt))}

    # ----------------------------------------------------------------- robot-specific hooks
    def _design_box(self, stock: NDArray[np.float64], low: float, high: float) -> Any:
        """The design space as ``(low, high)`` vectors (or a Box): ``design_bounds`` times the
        stock design (Appendix C). An override with an absolute box (Go1's) is refused other
        ``design_bounds``, unless its box depends on them."""
        return low * stock, high * stock

    def _load_spec(self) -> mujoco.MjSpec:
        """The stock model, with marker sites added at their stock positions."""
        raise NotImplementedError

    def _geometry(self, design: NDArray[np.float64]) -> dict[SpecKey, NDArray[np.float64]]:
        """Every spec attribute that depends on the design, as a function of the design."""
        raise NotImplementedError

    def _markers(self) -> list[Marker]:
        raise NotImplementedError

    def _limb_lengths(self, design: NDArray[np.float64]) -> dict[str, float]:
        raise NotImplementedError

    #: The robot's state observation as data (``cosil.envs.observation``), if it declares it:
    #: ``_robot_obs`` and ``_obs_structure`` follow from it, and an export writes it out.
    obs_parts: ClassVar[tuple[ObsPart, ...]] = ()

    def _robot_obs(self) -> NDArray[np.float64]:
        """The stock Gymnasium observation (without the design): :attr:`obs_parts`, or a
        robot's own override."""
        if not self.obs_parts:
            raise NotImplementedError(f"{self.robot}: declare obs_parts or define _robot_obs")
        return observe(self.data, self.obs_parts)

    def _obs_structure(self) -> dict[str, int]:
        """The sizes of ``_robot_obs()``'s parts, in order (e.g. ``{"qpos": 8, "qvel": 9}``)."""
        if not self.obs_parts:
            raise NotImplementedError(f"{self.robot}: declare obs_parts or define _obs_structure")
        return {p.field: p.read(self.data).size for p in self.obs_parts}

    def _reset_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Start qpos, qvel: ``init_qpos/init_qvel`` plus the stock reset noise."""
        raise NotImplementedError

    def _x_position(self) -> float:
        """The forward position whose change is the forward velocity."""
        return float(self.data.qpos[0])

    def _reward(
        self, action: NDArray[np.float64], x_before: float
    ) -> tuple[float, dict[str, float], bool]:
        """The reward, its terms and whether the robot is unhealthy (terminates)."""
        raise NotImplementedError

    def start_obs_rule(self) -> StartObsRule:
        """How the start observation depends on the design (:mod:`cosil.envs.start_states`),
        for Eq. (14) at each candidate's own start states. A robot of your own says so here;
        when its root height is the only design-dependent entry and its geometry is affine in
        the design, ``return root_height_rule(self, height_index=I)`` (I: the height's index in
        the observation). May recompile the model: call ``reset()`` before stepping."""
        raise ValueError(
            f"{self.robot}: {type(self).__name__} does not say how its start observation depends "
            "on its design, which surrogate_states 'candidate' needs: define start_obs_rule() "
            "(see cosil.envs.start_states.root_height_rule and examples/hopper_robot.py), or "
            "choose surrogate_states 'swapped' or 'replay'"
        )

    # ----------------------------------------------------------------------- design handling
    #: Relative tolerance at the design bounds (:data:`cosil.envs.design_checks.BOUND_RTOL`).
    BOUND_RTOL = checks.BOUND_RTOL

    def validate_design(self, design: Any) -> NDArray[np.float64]:
        """The design as a float64 vector, or ValueError naming robot, index, value and bound.
        Values within ``BOUND_RTOL`` (relative) of a bound count as on it."""
        box = self.design_space
        return checks.checked_design(
            design, robot=self.robot, names=self.design_names, low=box.low, high=box.high,
            rtol=self.BOUND_RTOL,
        )  # fmt: skip

    def set_design(self, design: Any) -> None:
        """Rebuild the model for ``design``; call ``reset()`` before the next step."""
        xi = self.validate_design(design)
        self._compile(xi)
        self.design = xi.copy()
        # Keep the stock clearance between the lowest geom and the floor (no drop, no overlap).
        self.init_qpos[self.root_z_qpos] += self._stock_clearance - self._lowest_point()
        self._height_scale = self._standing_height() / self._stock_height
        self._needs_reset = True

    @property
    def height_scale(self) -> float:
        """Standing height of this design relative to the stock design's (scales health)."""
        return getattr(self, "_height_scale", 1.0)

    def _read(self, key: SpecKey) -> NDArray[np.float64]:
        return np.array(getattr(self._element(key), key[2]), dtype=np.float64)

    def _element(self, key: SpecKey) -> Any:
        """The spec element a ``_geometry`` key names, or a ValueError saying what is wrong."""
        kind, name, attr = key
        find = getattr(self._spec, kind, None)
        element = find(name) if callable(find) else None
        if element is None or not hasattr(element, attr):
            raise ValueError(
                f"{type(self).__name__}._geometry: {key!r} names no spec {kind} {name!r} with "
                f"an attribute {attr!r} (kinds: body, geom, joint, site, ...; names as in "
                "the model)"
            )
        return element

    def _compile(self, design: NDArray[np.float64]) -> None:
        for key, value in self._geometry(design).items():
            element, attr = self._element(key), key[2]
            # stock + delta: exactly the stock number at the default design.
            setattr(element, attr, self._stock_values[key] + (value - self._default_geometry[key]))
            if attr == "fromto":  # after a compile, fromto capsules need size set alongside
                element.size = self._stock_sizes[key]
        model = self._spec.compile()
        data = mujoco.MjData(model)
        if self.total_mass is not None:  # what the stock settotalmass did, on the model
            mujoco.mj_setTotalmass(model, self.total_mass)
            mujoco.mj_setConst(model, data)
        self._use_model(model, data)
        self._scratch = mujoco.MjData(self.model)
        self._site_ids = [
            (self.model.site(m.site).id, self.model.site(m.base).id) for m in self._markers_used
        ]
        self._limbs = self._limb_lengths(design)

    def _posed(self, qpos: NDArray[np.float64]) -> mujoco.MjData:
        """The scratch data at ``qpos`` with positions computed (the sim data is untouched)."""
        self._scratch.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self._scratch)
        return self._scratch

    def _lowest_point(self) -> float:
        """Height of the lowest point of the robot's geoms in the start pose."""
        return lowest_point(self.model, self._posed(self.init_qpos))

    def _geom_lowest_points(self, qpos: NDArray[np.float64]) -> NDArray[np.float64]:
        """Each robot geom's lowest point at ``qpos`` (the current model)."""
        return geom_lowest_points(self.model, self._posed(qpos))

    def _standing_height(self) -> float:
        return float(self._posed(self.init_qpos).xpos[1, 2])

    # ------------------------------------------------------------------------ gym interface
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        if options and "design" in options:
            self.set_design(options["design"])
        super().reset(seed=seed)  # seeds np_random, which _reset_state draws the noise from
        mujoco.mj_resetData(self.model, self.data)
        self.set_state(*self._reset_state())
        self._needs_reset = False
        obs = self._get_obs()
        info = {"features": self.marker_features(), "design": self.design.copy()}
        if self.render_mode == "human":
            self.render()
        return obs, info

    def _get_obs(self) -> NDArray[np.float64]:
        # The design is appended to the state, as the authors' code did (pi(a | s, xi)).
        return np.concatenate([self._robot_obs(), self.design])

    def step(
        self, action: NDArray[np.floating]
    ) -> tuple[NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError(f"{self.robot}: the design changed; call reset() before step()")
        action = np.asarray(action, dtype=np.float64)
        x_before = self._x_position()
        warned = sum(self.data.warning[w].number for w in _UNSTABLE_WARNINGS)
        self._simulate(action)
        unstable = bool(
            sum(self.data.warning[w].number for w in _UNSTABLE_WARNINGS) > warned
            or not np.all(np.isfinite(self.data.qpos))
            or not np.all(np.isfinite(self.data.qvel))
        )
        if unstable:
            obs = np.nan_to_num(self._get_obs(), nan=0.0, posinf=0.0, neginf=0.0)
            info = {"unstable": True, "features": np.zeros(self.feature_dim), "design": self.design}
            return obs, 0.0, True, False, info
        reward, terms, terminated = self._reward(action, x_before)
        info = {
            **terms,
            "x_position": self._x_position(),
            "features": self.marker_features(),
            "design": self.design.copy(),
            "unstable": False,
        }
        if self.render_mode == "human":
            self.render()
        return self._get_obs(), float(reward), bool(terminated), False, info

    # ---------------------------------------------------------------------- marker features
    @property
    def feature_dim(self) -> int:
        return len(self._markers_used) * (4 if self.planar else 6)

    def marker_features(self) -> NDArray[np.float64]:
        """phi(s) of the current state (Sec. 3.2; :func:`cosil.envs.features.marker_features`)."""
        return marker_features(
            self.model, self._scratch, self.data, self._markers_used, self._site_ids,
            self._limbs, planar=self.planar,
        )  # fmt: skip

    # ---------------------------------------------------------------------------- rendering
    #: Multiplier of the robot's fixed camera distance (None: 1). Set it to one value for
    #: several designs to picture them at the same scale.
    camera_scale: float | None = None

    def _camera(self) -> mujoco.MjvCamera:
        """A camera following the torso at a distance fixed per robot (not per design)."""
        if self._framing is None:
            fovy, aspect = self.model.vis.global_.fovy, self.width / self.height
            self._framing = self._view_ref.fit(self.view, fovy, aspect)
        cam = self._framing.camera(self.data.xpos[1])
        cam.distance *= self.camera_scale or 1.0
        if self.render_mode == "human":  # the viewer follows the torso itself, smoothly
            cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            cam.trackbodyid = 1
        return cam
