"""The morphology-independent marker features phi(s) of Sec. 3.2 (Appendix D)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Marker:
    """A motion-capture marker of phi(s): a site measured relative to a base site.

    Attributes:
        kind: the marker set it belongs to (``"foot"``, ``"knee"``, ``"hand"``).
        site: the marker site's name.
        base: the site of the limb base (hip or shoulder joint).
        limb: key into ``_limb_lengths(design)``: the length that normalises this marker.
    """

    kind: str
    site: str
    base: str
    limb: str


def marker_features(
    model: mujoco.MjModel,
    scratch: mujoco.MjData,
    data: mujoco.MjData,
    markers: Sequence[Marker],
    site_ids: Sequence[tuple[int, int]],
    limbs: Mapping[str, float],
    *,
    planar: bool,
) -> NDArray[np.float64]:
    """phi(s) of ``data``'s state: per marker, the position and velocity relative to its limb
    base, divided by the limb length; planar robots keep (x, z); 3-D robots are expressed in
    the torso's heading frame. ``scratch`` is overwritten (the simulation is untouched)."""
    d = scratch
    d.qpos[:] = data.qpos
    d.qvel[:] = data.qvel
    mujoco.mj_kinematics(model, d)
    mujoco.mj_comPos(model, d)
    mujoco.mj_comVel(model, d)
    vel = np.zeros(6)
    out = []
    rot = None if planar else heading_rotation(d)
    for marker, (site, base) in zip(markers, site_ids, strict=True):
        mujoco.mj_objectVelocity(model, d, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
        v_site = vel[3:].copy()
        mujoco.mj_objectVelocity(model, d, mujoco.mjtObj.mjOBJ_SITE, base, vel, 0)
        p = d.site_xpos[site] - d.site_xpos[base]
        v = v_site - vel[3:]
        if planar:
            p, v = p[[0, 2]], v[[0, 2]]
        else:
            p, v = rot @ p, rot @ v
        out.append(np.concatenate([p, v]) / limbs[marker.limb])
    return np.concatenate(out)


def heading_rotation(d: mujoco.MjData) -> NDArray[np.float64]:
    """World-to-heading rotation: undo the torso's yaw only."""
    xmat = d.xmat[1].reshape(3, 3)
    yaw = np.arctan2(xmat[1, 0], xmat[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
