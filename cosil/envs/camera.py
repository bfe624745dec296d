"""The camera designs are pictured with (paper Figs. 8-10).

Each robot is framed once, from its *default* design's box in the start pose: the camera distance
is then the same for every design of that robot, so a longer limb looks longer instead of being
zoomed away. A free camera follows the torso horizontally; its look-at height stays fixed, so the
floor line is the same in every frame and designs stand on common ground.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np
from numpy.typing import NDArray

__all__ = ["Framing", "Reference", "View", "frame_reference", "reference", "robot_box"]


@dataclass(frozen=True)
class View:
    """Where a robot is seen from and how much of the frame its default design fills.

    Attributes:
        azimuth: degrees; 90 looks along +y at the x-z plane (a side view, +x to the right),
            135 from the front-right (a three-quarter view).
        elevation: degrees, negative looks down.
        fill: fraction of the frame's height or width (whichever binds) the default design's box
            fills; the rest is room for larger designs and for the gait.
        floor: fraction of the frame's height below the default design's lowest point.
    """

    azimuth: float = 90.0
    elevation: float = -10.0
    fill: float = 0.6
    floor: float = 0.08


@dataclass(frozen=True)
class Framing:
    """A robot's fixed camera: distance, look-at height and offset from the torso."""

    view: View
    distance: float
    lookat_z: float
    offset: tuple[float, float]  #: look-at (x, y) minus the torso's, at the default design

    def camera(self, torso_xy: NDArray[np.floating]) -> mujoco.MjvCamera:
        """The camera for a frame whose torso is at ``torso_xy``."""
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = (torso_xy[0] + self.offset[0], torso_xy[1] + self.offset[1], self.lookat_z)
        cam.distance = self.distance
        cam.azimuth = self.view.azimuth
        cam.elevation = self.view.elevation
        return cam


def robot_box(
    model: mujoco.MjModel, data: mujoco.MjData
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World-aligned box (low, high corners) around the robot's geoms (not the world body's),
    from each geom's local bounding box (``geom_aabb``: primitives and meshes alike) and the
    geom poses in ``data``, which ``mj_kinematics`` must have computed."""
    geoms = np.flatnonzero(model.geom_bodyid > 0)
    rot = data.geom_xmat[geoms].reshape(-1, 3, 3)
    aabb = model.geom_aabb[geoms]
    centre = data.geom_xpos[geoms] + np.einsum("gij,gj->gi", rot, aabb[:, :3])
    half = np.einsum("gij,gj->gi", np.abs(rot), aabb[:, 3:])
    return (centre - half).min(axis=0), (centre + half).max(axis=0)


@dataclass(frozen=True)
class Reference:
    """The default design's :func:`robot_box` in the start pose and its torso's position."""

    low: NDArray[np.float64]
    high: NDArray[np.float64]
    torso: NDArray[np.float64]

    def fit(self, view: View, fovy: float, aspect: float) -> Framing:
        """:func:`frame_reference` of this box."""
        return frame_reference((self.low, self.high), self.torso, view, fovy, aspect)


def reference(model: mujoco.MjModel, data: mujoco.MjData) -> Reference:
    """The :class:`Reference` of the robot posed in ``data`` (kinematics computed)."""
    return Reference(*robot_box(model, data), data.xpos[1].copy())


def frame_reference(
    box: tuple[NDArray[np.float64], NDArray[np.float64]],
    torso: NDArray[np.float64],
    view: View,
    fovy: float,
    aspect: float,
) -> Framing:
    """The framing that shows ``box`` (the default design's :func:`robot_box`, its torso at
    ``torso``) at ``view.fill`` of a frame ``aspect`` (width / height) wide, seen from ``view``
    with a vertical field of view ``fovy`` degrees: the box's corners are projected through the
    perspective camera, its lowest corner ``view.floor`` above the bottom edge."""
    low, high = box
    corners = np.array(
        [[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
    )
    centre = (low + high) / 2
    tan_half = math.tan(math.radians(fovy) / 2)
    eye = _Eye(view, tan_half)
    size = float(np.linalg.norm(high - low))

    def spans(distance: float) -> tuple[float, float]:
        """(the look-at height that puts the lowest corner on the floor line, the box's
        larger share of the frame's height or width) at ``distance``."""
        # Raising the look-at point lowers the robot in the frame.
        z = _bisect(
            lambda z: (
                (2 * view.floor - 1) - eye.project(corners, (*centre[:2], z), distance)[1].min()
            ),
            low[2] - size,
            high[2] + size,
        )
        x, y = eye.project(corners, (*centre[:2], z), distance)
        return z, max((y.max() - y.min()) / 2, (x.max() - x.min()) / (2 * aspect))

    distance = _bisect(lambda d: view.fill - spans(d)[1], 0.8 * size, 20 * size)
    return Framing(
        view=view,
        distance=float(distance),
        lookat_z=float(spans(distance)[0]),
        offset=(float(centre[0] - torso[0]), float(centre[1] - torso[1])),
    )


@dataclass(frozen=True)
class _Eye:
    """MuJoCo's free camera geometry for one (azimuth, elevation), as ``mjv_updateCamera``."""

    view: View
    tan_half: float

    @cached_property
    def _axes(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(forward, right, up), computed once: the framing's bisections project ~1,600 times."""
        az, el = math.radians(self.view.azimuth), math.radians(self.view.elevation)
        forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        return forward, right, np.cross(right, forward)

    def project(
        self, points: NDArray[np.float64], lookat: tuple[float, ...], distance: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Screen (x, y) of ``points``, in units of half the frame's height (y up)."""
        forward, right, up = self._axes
        rel = points - (np.asarray(lookat) - distance * forward)
        depth = rel @ forward
        return (rel @ right) / depth / self.tan_half, (rel @ up) / depth / self.tan_half


def _bisect(f: Callable[[float], float], lo: float, hi: float, steps: int = 40) -> float:
    """A root of ``f``, increasing from ``f(lo) < 0`` to ``f(hi) > 0``, by bisection."""
    for _ in range(steps):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return (lo + hi) / 2
