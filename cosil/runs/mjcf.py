"""A robot's model at one design as self-contained MJCF: the XML that plain
``mujoco.MjModel.from_xml_path`` loads into the very model the environment simulates.

``MjSpec.to_xml`` alone is not that model: it prints numbers with 6 significant digits (a
HalfCheetah trajectory then drifts by 0.1 within 100 steps), it writes the spec, not what was
done to the compiled model (HalfCheetah's ``mj_setTotalmass`` keeps 14 kg where the spec's geoms
weigh 19.4), and the start height a design gets lives in the environment's ``init_qpos``. So
the compiled model's masses and inertias are written as explicit inertials, the start state as
a keyframe, and every number of the bodies, joints, geoms, sites and keys is rewritten from the
compiled model at full precision (Python's shortest round-trip form).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from cosil.envs.base import CoDesignEnv

#: The keyframe that holds the design's start state (no reset noise).
START_KEY = "start"

# Per MJCF element kind: its model id -> the compiled arrays its numeric attributes hold.
_Reader = Callable[[mujoco.MjModel, int], dict[str, NDArray[np.float64]]]
_READERS: dict[str, _Reader] = {
    "body": lambda m, i: {"pos": m.body_pos[i], "quat": m.body_quat[i]},
    "inertial": lambda m, i: {
        "pos": m.body_ipos[i],
        "quat": m.body_iquat[i],
        "mass": m.body_mass[i : i + 1],
        "diaginertia": m.body_inertia[i],
    },
    "joint": lambda m, i: {
        "pos": m.jnt_pos[i],
        "axis": m.jnt_axis[i],
        "range": m.jnt_range[i],
        "ref": m.qpos0[m.jnt_qposadr[i] : m.jnt_qposadr[i] + 1],
    },
    "geom": lambda m, i: {"pos": m.geom_pos[i], "quat": m.geom_quat[i], "size": m.geom_size[i]},
    "site": lambda m, i: {"pos": m.site_pos[i], "quat": m.site_quat[i], "size": m.site_size[i]},
    "key": lambda m, i: {
        "qpos": m.key_qpos[i],
        "qvel": m.key_qvel[i],
        "time": m.key_time[i : i + 1],
    },
}


def exact_mjcf(env: CoDesignEnv) -> str:
    """The MJCF of ``env``'s model at its current design, with a ``start`` keyframe holding
    the design's start state (``init_qpos``, ``init_qvel``; the reset noise is not in it)."""
    model = env.model
    spec = env._spec.copy()  # noqa: SLF001 - the env's own edited spec, read, never changed
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    for i, body in enumerate(spec.bodies):
        if i == 0:
            continue  # the world body has no inertia
        if body.name != model.body(i).name:
            raise ValueError(f"spec body {i} is {body.name!r}, the model's {model.body(i).name!r}")
        body.explicitinertial = True
        body.mass = float(model.body_mass[i])
        body.inertia = model.body_inertia[i]
        body.ipos = model.body_ipos[i]
        body.iquat = model.body_iquat[i]
        body.fullinertia = np.full(6, np.nan)
    names = {key.name for key in spec.keys}
    if START_KEY in names:
        raise ValueError(f"{env.robot}: the model already has a keyframe named {START_KEY!r}")
    spec.add_key(name=START_KEY, qpos=env.init_qpos, qvel=env.init_qvel, time=0.0)
    spec.visual.global_.offwidth = model.vis.global_.offwidth
    spec.visual.global_.offheight = model.vis.global_.offheight
    written = spec.to_xml()
    keyed = spec.compile()  # the env's model and the keyframe: its ids order the elements
    return _full_precision(written, model, keyed, env.robot)


def _full_precision(xml: str, model: mujoco.MjModel, keyed: mujoco.MjModel, robot: str) -> str:
    """``xml`` with every number it shares with ``model`` (keyframes: ``keyed``) at full
    precision."""
    root = ET.fromstring(xml)
    for kind, element, index in _elements(root, keyed, robot):
        values = _READERS[kind](keyed if kind == "key" else model, index)
        if kind == "site":  # the writer leaves out a size whose first number is the default's
            element.set("size", " ".join(_number(float(v)) for v in values["size"]))
        for attr, text in element.attrib.items():
            if attr in values:
                element.set(attr, _exact(text, values[attr]))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def _elements(
    root: ET.Element, model: mujoco.MjModel, robot: str
) -> Iterator[tuple[str, Any, int]]:
    """(kind, XML element, model id) of every body, inertial, joint, geom, site and key, ids
    counted in document order (the compiler's order); a name that disagrees is an error."""
    counts = dict.fromkeys(("body", "joint", "geom", "site"), 0)
    counts["body"] = 1  # id 0 is the world body, <worldbody> itself
    worldbody = root.find("worldbody")
    keyframe = root.find("keyframe")
    tree = [*(worldbody.iter() if worldbody is not None else ())]
    tree += [*(keyframe.iter("key") if keyframe is not None else ())]
    body_of: dict[int, int] = {}
    for element in tree:
        kind = "joint" if element.tag == "freejoint" else element.tag
        if kind == "inertial":
            yield kind, element, body_of[id(element)]
            continue
        if kind == "key":  # unnamed keys of <size nkey> are not written: found by name
            if element.get("name"):
                yield (
                    kind,
                    element,
                    mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, element.get("name")),
                )
            continue
        if kind not in counts:
            continue
        index = counts[kind]
        counts[kind] += 1
        name = element.get("name")
        obj = mujoco.mjtObj.__members__[f"mjOBJ_{kind.upper()}"]
        if name is not None and mujoco.mj_name2id(model, obj, name) != index:
            raise ValueError(f"{robot}: MJCF {kind} {name!r} is not the model's {kind} {index}")
        if kind == "body":
            for child in element.findall("inertial"):
                body_of[id(child)] = index
        yield kind, element, index
    n_model = {"body": model.nbody, "joint": model.njnt, "geom": model.ngeom}
    n_model["site"] = model.nsite
    if counts != n_model:
        raise ValueError(f"{robot}: the MJCF has {counts} elements, the model {n_model}")


def _exact(text: str, value: NDArray[np.float64]) -> str:
    """``value`` written as ``text`` was (as many numbers), at full precision; ``text`` kept
    where it is no rounding of ``value`` (an attribute the compiler derives differently)."""
    printed = np.array(text.split(), dtype=np.float64)
    full = np.asarray(value, np.float64).ravel()[: printed.size]
    if full.size != printed.size or not np.allclose(printed, full, rtol=1e-5, atol=1e-9):
        return text
    return " ".join(_number(float(v)) for v in full)


def _number(v: float) -> str:
    """The shortest text that reads back as exactly ``v`` ("0.7", not "0.69999999999999996")."""
    text = repr(v)
    return text[:-2] if text.endswith(".0") else text
