"""The Unitree Go1 quadruped as an ``mujoco.MjSpec`` built from primitive shapes (Appendix F).

Provenance and licence: every kinematic, inertial, joint, actuator and contact number below is
taken from MuJoCo Menagerie's ``unitree_go1/go1.xml`` (Copyright Unitree Robotics, released under
the BSD-3-Clause licence; Menagerie model by Google DeepMind), listed with their source in
``docs/go1.md``. No Menagerie file is read, copied or downloaded: the meshes are
replaced by the model's own collision primitives (trunk box and cylinders, hip cylinders, thigh
and calf capsules, foot spheres), which Menagerie already uses for collisions, made visible.

Differences from Menagerie, all deliberate:

* actuators are torque motors (the paper's force control) with ``ctrlrange`` [-1, 1] and
  ``gear`` = the Menagerie force limit (23.7 N m abduction and hip, 35.55 N m knee), instead of
  position servos; ``forcerange`` keeps the same limits;
* a floor plane with a checker material, a skybox and a directional light (as Menagerie's
  ``scene.xml``, with an 8 x 48 skybox instead of 512 x 3072, which took 60 ms of each 61 ms
  compile), and marker sites (hips, knees, feet) that do not touch dynamics;
* the design (below) edits the calves and the abduction joint range.

Design: ``calf_lengths`` (FR, FL, RR, RL), the knee-to-foot-centre distance (stock 0.213 m), and
``abduction_range`` r: every abduction joint's range is [-r, r] (stock 0.863 rad). A calf of
length c is the stock calf stretched along its own axis (the calf frame's z) by k = c / 0.213:

* foot sphere and foot site at (0, 0, -c); the two calf capsules' endpoints have z scaled by k
  (their 0.02 m forward bend and 0.01 m radius stay, as a stretched tube keeps its section);
* the calf's mass is unchanged (the paper gives no mass rule; the total stays 12.74 kg); its
  centre of mass z is scaled by k (x, y stay);
* inertia: a stretch along z with fixed mass multiplies the second moment along z, S_z, by k^2
  and keeps S_x, S_y. The calf's third principal axis lies within 0.7 degrees of its z axis, so in
  the stock principal frame (``iquat`` kept) I_1 = S_2 + S_3 and I_2 = S_1 + S_3 gain
  (k^2 - 1) S_3 and the axial I_3 = S_1 + S_2 is unchanged, where S_3 = (I_1 + I_2 - I_3) / 2.
  The transverse moments thus grow about as k^2 (S_3 is 98% of them), the axial one, which only
  depends on the tube's section, not at all; scaling all three by k^2 would make a longer thin
  rod spin harder about its own axis, which no stretched rod does.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray

LEGS = ("FR", "FL", "RR", "RL")
#: (x sign, y sign) of each leg: x + to the front, y + to the left.
LEG_SIGNS = {"FR": (1.0, -1.0), "FL": (1.0, 1.0), "RR": (-1.0, -1.0), "RL": (-1.0, 1.0)}

THIGH_LENGTH = 0.213  # hip (thigh joint) to knee
CALF_LENGTH = 0.213  # knee to foot centre, Menagerie's stock calf
ABDUCTION_RANGE = 0.863  # Menagerie's abduction range, +-rad
FOOT_RADIUS = 0.023
TORQUE_LIMITS = {"hip": 23.7, "thigh": 23.7, "calf": 35.55}  # N m, per joint of a leg
HOME_JOINTS = (0.0, 0.9, -1.8)  # abduction, hip, knee: Menagerie's "home" keyframe
HOME_TRUNK_Z = 0.27

TRUNK_POS = (0.0, 0.0, 0.445)
TRUNK_MASS = 5.204
TRUNK_IPOS = (0.0223, 0.002, -0.0005)
TRUNK_INERTIA = (0.0716565, 0.0630105, 0.0168101)
TRUNK_IQUAT = (-0.00342088, 0.705204, 0.000106698, 0.708996)

HIP_X, HIP_Y, THIGH_Y = 0.1881, 0.04675, 0.08
HIP_MASS = 0.68
HIP_INERTIA = (0.000734064, 0.000468438, 0.000398719)
HIP_IPOS = (0.0049166, 0.00762615, -8.865e-05)  # times (-x sign, -y sign) of the leg
HIP_IQUAT = {
    "FR": (0.507341, 0.514169, 0.495027, 0.482891),
    "FL": (0.482891, 0.495027, 0.514169, 0.507341),
    "RR": (0.495027, 0.482891, 0.507341, 0.514169),
    "RL": (0.514169, 0.507341, 0.482891, 0.495027),
}
THIGH_MASS = 1.009
THIGH_INERTIA = (0.00478717, 0.00460903, 0.000709268)
THIGH_IPOS = (-0.00304722, 0.019315, -0.0305004)  # y times (-y sign) of the leg
THIGH_IQUAT = {
    "right": (0.65243, -0.0272313, 0.0775126, 0.753383),
    "left": (0.753383, 0.0775126, -0.0272313, 0.65243),
}
CALF_MASS = 0.195862
CALF_INERTIA = (0.00149767, 0.00148468, 3.58427e-05)
CALF_IPOS = (0.00429862, 0.000976676, -0.146197)
CALF_IQUAT = (0.691246, 0.00357467, 0.00511118, 0.722592)

JOINT_RANGES = {"thigh": (-0.686, 4.501), "calf": (-2.818, -0.888)}
JOINT_DAMPING = {"hip": 1.0, "thigh": 2.0, "calf": 2.0}
ARMATURE = 0.01
FRICTIONLOSS = 0.2

# Contact parameters of Menagerie's default classes.
BODY_FRICTION = (0.6, 0.005, 0.0001)  # friction="0.6": the other two are MuJoCo's defaults
FOOT_FRICTION = (0.8, 0.02, 0.01)
FOOT_SOLIMP = (0.015, 1.0, 0.031)
MARGIN = 0.001

_CAPSULE = mujoco.mjtGeom.mjGEOM_CAPSULE
_CYLINDER = mujoco.mjtGeom.mjGEOM_CYLINDER
_BOX = mujoco.mjtGeom.mjGEOM_BOX
_SPHERE = mujoco.mjtGeom.mjGEOM_SPHERE
_QX90 = (1.0, 1.0, 0.0, 0.0)  # Menagerie's unnormalised quarter turns (normalised below)
_QY90 = (1.0, 0.0, 1.0, 0.0)

_RGBA_TRUNK = (0.25, 0.27, 0.3, 1.0)
_RGBA_LEG = (0.12, 0.12, 0.14, 1.0)
_RGBA_FOOT = (0.75, 0.2, 0.15, 1.0)


def _unit(q: Sequence[float]) -> NDArray[np.float64]:
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q)


def calf_attributes(calf: float) -> dict[tuple[str, str, str], NDArray[np.float64]]:
    """The calf-dependent spec attributes of one leg, keyed ``(kind, suffix, attribute)``.

    The element's name is ``f"{leg}_{suffix}"``; the formulas are the module docstring's stretch.
    """
    k = calf / CALF_LENGTH
    i1, i2, i3 = CALF_INERTIA
    s_axial = 0.5 * (i1 + i2 - i3)  # second moment along the (principal) calf axis
    grow = (k * k - 1.0) * s_axial
    x, y, z = CALF_IPOS
    return {
        ("geom", "calf1", "fromto"): np.array([0.0, 0.0, 0.0, 0.02, 0.0, -0.13 * k]),
        ("geom", "calf2", "fromto"): np.array([0.02, 0.0, -0.13 * k, 0.0, 0.0, -0.2 * k]),
        ("geom", "foot", "pos"): np.array([0.0, 0.0, -calf]),
        ("site", "foot", "pos"): np.array([0.0, 0.0, -calf]),
        ("body", "calf", "ipos"): np.array([x, y, z * k]),
        ("body", "calf", "inertia"): np.array([i1 + grow, i2 + grow, i3]),
    }


def _collision(body: mujoco.MjsBody, rgba: Sequence[float], **attrs) -> mujoco.MjsGeom:
    """A collision geom with Menagerie's body-contact defaults (condim 1, friction 0.6)."""
    geom = body.add_geom(condim=1, friction=list(BODY_FRICTION), margin=MARGIN, rgba=list(rgba))
    for name, value in attrs.items():
        setattr(geom, name, value)
    return geom


def _inertial(
    body: mujoco.MjsBody,
    mass: float,
    ipos: Sequence[float],
    inertia: Sequence[float],
    iquat: Sequence[float],
) -> None:
    body.explicitinertial = True
    body.mass = mass
    body.ipos = list(ipos)
    body.inertia = list(inertia)
    body.iquat = list(_unit(iquat))


def _add_scene(spec: mujoco.MjSpec) -> None:
    # A small skybox: Menagerie's 512 x 3072 gradient took 60 ms of each 61 ms compile.
    spec.add_texture(
        name="skybox",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.3, 0.5, 0.7],
        rgb2=[0.0, 0.0, 0.0],
        width=8,
        height=48,
    )
    grid = spec.add_texture(name="groundplane", type=mujoco.mjtTexture.mjTEXTURE_2D)
    grid.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    grid.mark = mujoco.mjtMark.mjMARK_EDGE
    grid.rgb1, grid.rgb2, grid.markrgb = [0.2, 0.3, 0.4], [0.1, 0.2, 0.3], [0.8, 0.8, 0.8]
    grid.width, grid.height = 300, 300
    material = spec.add_material(name="groundplane", texrepeat=[5, 5], texuniform=True)
    material.reflectance = 0.2
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "groundplane"
    # The floor keeps MuJoCo's default contact (friction 1, condim 3), as Menagerie's scene.
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], material="groundplane"
    )
    spec.worldbody.add_light(
        name="sun", pos=[0, 0, 1.5], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]


def _add_trunk_geoms(trunk: mujoco.MjsBody) -> None:
    _collision(trunk, _RGBA_TRUNK, name="trunk", type=_BOX, size=[0.125, 0.04, 0.057])
    for side, y in (("right", -0.04), ("left", 0.04)):
        _collision(
            trunk,
            _RGBA_TRUNK,
            name=f"trunk_{side}",
            type=_CYLINDER,
            pos=[0, y, 0],
            quat=list(_unit(_QY90)),
            size=[0.058, 0.125, 0],
        )
    # The head: Menagerie's face plate and the capsules around it.
    _collision(trunk, _RGBA_TRUNK, type=_BOX, pos=[0.25, 0, 0], size=[0.005, 0.06, 0.05])
    for y in (0.06, -0.06):
        _collision(trunk, _RGBA_TRUNK, type=_CAPSULE, pos=[0.25, y, -0.01], size=[0.009, 0.035, 0])
    _collision(
        trunk,
        _RGBA_TRUNK,
        type=_CAPSULE,
        pos=[0.25, 0, -0.05],
        quat=list(_unit(_QX90)),
        size=[0.01, 0.06, 0],
    )
    _collision(
        trunk,
        _RGBA_TRUNK,
        type=_CAPSULE,
        pos=[0.255, 0, 0.0355],
        quat=list(_unit(_QX90)),
        size=[0.021, 0.052, 0],
    )


def _add_joint(
    body: mujoco.MjsBody, name: str, axis: Sequence[float], lo: float, hi: float, damping: float
) -> None:
    body.add_joint(
        name=name,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=list(axis),
        range=[lo, hi],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        damping=damping,
        armature=ARMATURE,
        frictionloss=FRICTIONLOSS,
    )


def _add_leg(trunk: mujoco.MjsBody, leg: str, calf: float, abduction_range: float) -> None:
    sx, sy = LEG_SIGNS[leg]
    side = "left" if sy > 0 else "right"
    hip = trunk.add_body(name=f"{leg}_hip", pos=[sx * HIP_X, sy * HIP_Y, 0.0])
    _inertial(
        hip,
        HIP_MASS,
        (-sx * HIP_IPOS[0], -sy * HIP_IPOS[1], HIP_IPOS[2]),
        HIP_INERTIA,
        HIP_IQUAT[leg],
    )
    _add_joint(
        hip, f"{leg}_hip_joint", (1, 0, 0), -abduction_range, abduction_range, JOINT_DAMPING["hip"]
    )
    hip.add_site(name=f"{leg}_hip", pos=[0, 0, 0])  # marker base: the abduction joint's origin
    cyl = {"type": _CYLINDER, "quat": list(_unit(_QX90))}
    _collision(hip, _RGBA_LEG, pos=[0, sy * 0.045, 0], size=[0.046, 0.02, 0], **cyl)
    _collision(hip, _RGBA_LEG, pos=[0, sy * 0.065, 0], size=[0.031, 0.02, 0], **cyl)
    if sx < 0:  # Menagerie gives the rear hips a third cylinder at the joint
        _collision(hip, _RGBA_LEG, pos=[0, 0, 0], size=[0.046, 0.02, 0], **cyl)

    thigh = hip.add_body(name=f"{leg}_thigh", pos=[0.0, sy * THIGH_Y, 0.0])
    x, y, z = THIGH_IPOS
    _inertial(thigh, THIGH_MASS, (x, -sy * y, z), THIGH_INERTIA, THIGH_IQUAT[side])
    _add_joint(
        thigh, f"{leg}_thigh_joint", (0, 1, 0), *JOINT_RANGES["thigh"], JOINT_DAMPING["thigh"]
    )
    for i, fromto in enumerate(
        ([-0.02, 0, 0, -0.02, 0, -0.16], [0, 0, 0, -0.02, 0, -0.1], [-0.02, 0, -0.16, 0, 0, -0.2])
    ):
        _collision(
            thigh,
            _RGBA_LEG,
            name=f"{leg}_thigh{i + 1}",
            type=_CAPSULE,
            size=[0.015, 0, 0],
            fromto=fromto,
        )

    shank = thigh.add_body(name=f"{leg}_calf", pos=[0.0, 0.0, -THIGH_LENGTH])
    attrs = calf_attributes(calf)
    _inertial(
        shank,
        CALF_MASS,
        attrs["body", "calf", "ipos"],
        attrs["body", "calf", "inertia"],
        CALF_IQUAT,
    )
    _add_joint(shank, f"{leg}_calf_joint", (0, 1, 0), *JOINT_RANGES["calf"], JOINT_DAMPING["calf"])
    shank.add_site(name=f"{leg}_knee", pos=[0, 0, 0])
    for part in ("calf1", "calf2"):
        fromto = list(attrs["geom", part, "fromto"])
        _collision(
            shank, _RGBA_LEG, name=f"{leg}_{part}", type=_CAPSULE, size=[0.01, 0, 0], fromto=fromto
        )
    shank.add_geom(
        name=f"{leg}_foot",
        type=_SPHERE,
        size=[FOOT_RADIUS, 0, 0],
        pos=list(attrs["geom", "foot", "pos"]),
        priority=1,
        condim=6,
        friction=list(FOOT_FRICTION),
        solimp=[*FOOT_SOLIMP, 0.5, 2.0],  # MuJoCo's default midpoint and power
        margin=MARGIN,
        rgba=list(_RGBA_FOOT),
    )
    shank.add_site(name=f"{leg}_foot", pos=list(attrs["site", "foot", "pos"]), size=[0.005, 0, 0])


def build_go1_spec(
    calf_lengths: Sequence[float] = (CALF_LENGTH,) * 4,
    abduction_range: float = ABDUCTION_RANGE,
) -> mujoco.MjSpec:
    """The Go1 spec for one design; the defaults give Menagerie's numbers exactly.

    Bodies ``trunk``, ``{leg}_hip``, ``{leg}_thigh``, ``{leg}_calf``; joints ``{leg}_hip_joint``
    (abduction), ``{leg}_thigh_joint``, ``{leg}_calf_joint``; motors ``{leg}_hip``,
    ``{leg}_thigh``, ``{leg}_calf``; geoms ``{leg}_foot``; sites ``{leg}_hip``, ``{leg}_knee``,
    ``{leg}_foot``, for ``leg`` in FR, FL, RR, RL (Menagerie's names and order).
    """
    calves = [float(c) for c in calf_lengths]
    if len(calves) != 4 or not all(np.isfinite(c) and c > 0 for c in calves):
        raise ValueError(f"calf_lengths={calf_lengths!r}: four positive lengths (FR, FL, RR, RL)")
    if not (np.isfinite(abduction_range) and abduction_range > 0):
        raise ValueError(f"abduction_range={abduction_range!r}: a positive range in rad")
    spec = mujoco.MjSpec()
    spec.modelname = "go1"
    spec.compiler.degree = False
    spec.option.timestep = 0.002
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 100.0
    _add_scene(spec)

    trunk = spec.worldbody.add_body(name="trunk", pos=list(TRUNK_POS))
    _inertial(trunk, TRUNK_MASS, TRUNK_IPOS, TRUNK_INERTIA, TRUNK_IQUAT)
    trunk.add_freejoint(name="root")
    trunk.add_site(name="imu", pos=[0, 0, 0])
    _add_trunk_geoms(trunk)
    for leg, calf in zip(LEGS, calves, strict=True):
        _add_leg(trunk, leg, calf, float(abduction_range))

    for leg in LEGS:
        for part, limit in TORQUE_LIMITS.items():
            motor = spec.add_actuator(
                name=f"{leg}_{part}",
                target=f"{leg}_{part}_joint",
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
            )
            motor.set_to_motor()
            # Actions in [-1, 1] are fractions of the joint's torque limit.
            motor.gear[0] = limit
            motor.ctrlrange = [-1.0, 1.0]
            motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            motor.forcerange = [-limit, limit]
            motor.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return spec


def home_qpos(trunk_z: float = HOME_TRUNK_Z) -> NDArray[np.float64]:
    """Menagerie's ``home`` keyframe: trunk level at ``trunk_z``, joints (0, 0.9, -1.8) per leg."""
    return np.array([0.0, 0.0, trunk_z, 1.0, 0.0, 0.0, 0.0, *(HOME_JOINTS * 4)])
