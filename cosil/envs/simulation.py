"""The few MuJoCo helpers a robot needs on top of ``gymnasium.Env``.

Gymnasium's ``MujocoEnv`` loads its model once, from an XML file, in its ``__init__``; the robots
here compile theirs from an edited :class:`mujoco.MjSpec` and compile it again whenever the
design changes. So they subclass ``gymnasium.Env`` directly and take from :class:`MujocoSimEnv`
what ``MujocoEnv`` would have given them, computed the same way (so that trajectories equal
Gymnasium's bit for bit): ``dt``, ``set_state``, stepping ``frame_skip`` physics steps per action
with ``mujoco.mj_step`` and rendering, offscreen (``"rgb_array"``: the frames of
:class:`mujoco.Renderer`, every model drawn in one OpenGL context, see :mod:`cosil.envs.offscreen`)
or in MuJoCo's passive viewer (``"human"``).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from cosil.envs.offscreen import OffscreenRenderer


class RenderingUnavailable(RuntimeError):
    """No OpenGL backend could be loaded for offscreen rendering."""


class MujocoSimEnv(gym.Env[NDArray[np.float64], NDArray[np.float32]]):
    """A Gymnasium environment simulating ``self.model`` with ``self.data``.

    Subclasses call :meth:`_use_model` with each model they compile, and may override
    :meth:`_camera` to frame the rendered scene.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"]}

    model: mujoco.MjModel
    data: mujoco.MjData
    init_qpos: NDArray[np.float64]
    init_qvel: NDArray[np.float64]

    def __init__(self, *, frame_skip: int, render_mode: str | None, width: int, height: int):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"{type(self).__name__}: render_mode={render_mode!r}; allowed: "
                f"{[None, *self.metadata['render_modes']]}"
            )
        self.frame_skip = frame_skip
        self.render_mode = render_mode
        self.width, self.height = width, height
        self._renderer: OffscreenRenderer | None = None
        self._viewer: Any = None

    def _use_model(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Simulate ``model`` from now on; its start state is ``data``'s (qpos0, zero qvel)."""
        self._close_renderer()  # a renderer is bound to the model it was made for
        # Only grow the offscreen buffer, as MujocoEnv does, so frames of any size fit.
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        self.model, self.data = model, data
        self.init_qpos = data.qpos.ravel().copy()
        self.init_qvel = data.qvel.ravel().copy()

    def _action_box(self) -> spaces.Box:
        """The actuators' control ranges, as float32 (MujocoEnv's action space)."""
        low, high = self.model.actuator_ctrlrange.copy().astype(np.float32).T
        return spaces.Box(low=low, high=high, dtype=np.float32)

    @property
    def dt(self) -> float:
        """Simulated seconds per ``step()``."""
        return self.model.opt.timestep * self.frame_skip

    def set_state(self, qpos: NDArray[np.floating], qvel: NDArray[np.floating]) -> None:
        """Set joint positions and velocities and recompute every derived quantity."""
        if np.shape(qpos) != (self.model.nq,) or np.shape(qvel) != (self.model.nv,):
            raise ValueError(
                f"set_state: qpos {np.shape(qpos)} and qvel {np.shape(qvel)} must have shapes "
                f"({self.model.nq},) and ({self.model.nv},)"
            )
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    def _simulate(self, ctrl: NDArray[np.float64]) -> None:
        """``frame_skip`` physics steps with ``ctrl`` applied."""
        if np.shape(ctrl) != (self.model.nu,):
            raise ValueError(f"action shape {np.shape(ctrl)}; expected ({self.model.nu},)")
        self.data.ctrl[:] = ctrl
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        # mj_step leaves contact forces (cfrc_ext, read by Humanoid) uncomputed without sensors.
        mujoco.mj_rnePostConstraint(self.model, self.data)

    # ---------------------------------------------------------------------------- rendering
    def _camera(self) -> mujoco.MjvCamera:
        """The camera frames are rendered from (default: MuJoCo's free camera)."""
        return mujoco.MjvCamera()

    def camera(self) -> mujoco.MjvCamera:
        """The camera the current state is rendered from."""
        return self._camera()

    @property
    def renderer(self) -> OffscreenRenderer | None:
        """The offscreen renderer of ``"rgb_array"`` frames, once one was rendered."""
        return self._renderer

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode == "rgb_array":
            return self._render_rgb()
        if self.render_mode == "human":
            self._render_human()
        return None

    def _render_rgb(self) -> NDArray[np.uint8]:
        if self._renderer is None:
            try:
                self._renderer = OffscreenRenderer(self.model, self.height, self.width)
            except Exception as exc:  # missing GL libraries: say which packages to install
                raise RenderingUnavailable(
                    f"offscreen rendering failed ({exc}): set MUJOCO_GL=egl (Debian: libegl1 "
                    "libgl1-mesa-dri) or MUJOCO_GL=osmesa (Debian: libosmesa6)"
                ) from exc
        self._renderer.update_scene(self.data, camera=self._camera())
        return self._renderer.render()

    def _render_human(self) -> None:
        import mujoco.viewer  # needs a display: imported only when a window is asked for

        if self._viewer is None:
            self._viewer = mujoco.viewer.launch_passive(
                self.model, self.data, show_left_ui=False, show_right_ui=False
            )
        camera = self._camera()
        with self._viewer.lock():
            for name in ("type", "trackbodyid", "distance", "elevation", "azimuth"):
                setattr(self._viewer.cam, name, getattr(camera, name))
            self._viewer.cam.lookat[:] = camera.lookat
        self._viewer.sync()

    def _close_renderer(self) -> None:
        for handle in (self._renderer, self._viewer):
            if handle is not None:
                handle.close()
        self._renderer = self._viewer = None

    def close(self) -> None:
        self._close_renderer()


def geom_lowest_points(model: mujoco.MjModel, data: mujoco.MjData) -> NDArray[np.float64]:
    """Height of each robot geom's lowest point (geoms not on the world body, in order), read
    off ``data``'s geom poses, which ``mj_kinematics`` must have computed."""
    geoms = np.flatnonzero(model.geom_bodyid > 0)
    z_axis = data.geom_xmat[geoms].reshape(-1, 3, 3)[:, 2]  # z-components of the local axes
    size = model.geom_size[geoms]
    kind = model.geom_type[geoms]
    sin = np.sqrt(np.maximum(0.0, 1.0 - z_axis[:, 2] ** 2))
    geom = mujoco.mjtGeom
    reach = np.select(
        [
            kind == geom.mjGEOM_SPHERE,
            kind == geom.mjGEOM_CAPSULE,
            kind == geom.mjGEOM_CYLINDER,
            kind == geom.mjGEOM_BOX,
        ],
        [
            size[:, 0],
            np.abs(z_axis[:, 2]) * size[:, 1] + size[:, 0],
            np.abs(z_axis[:, 2]) * size[:, 1] + size[:, 0] * sin,
            np.sum(np.abs(z_axis) * size, axis=1),
        ],
        default=np.sqrt(np.sum((z_axis * size) ** 2, axis=1)),  # ellipsoid-like bound
    )
    return data.geom_xpos[geoms, 2] - reach


def lowest_point(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Height of the lowest point of the robot's geoms (:func:`geom_lowest_points`)."""
    return float(np.min(geom_lowest_points(model, data)))
