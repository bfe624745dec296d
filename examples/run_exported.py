"""Run a design and policy that ``cosil export`` wrote, with numpy alone (no JAX, Flax, Optax).

    cosil export runs/quick-halfcheetah --design best --out exported/
    python examples/run_exported.py exported/ --episodes 3

It reads ``policy.npz`` and ``policy.json`` (the layers, their activations, how the output
becomes an action), makes the robot's environment at the exported design with
``gymnasium.make`` and prints each episode's return. A robot of your own needs its module:
``--robot-module examples/hopper_robot.py``. ``robot.xml`` is the same model for any MuJoCo
program: ``mujoco.MjModel.from_xml_path("exported/robot.xml")``, start state in keyframe
``start``; each environment step is ``frame_skip`` (``design.json``) physics steps.

An export from someone else is read as data, and anything amiss is one error line naming the
file: no file is opened through a link or waited on (a FIFO), each has a size cap; each array
of ``policy.npz`` must be the float32 array ``policy.json`` declares, checked by its declared
size and header before a byte of it is inflated (no pickle, no zip bomb); ``design.json`` must
name the robot's own cosil environment (``gymnasium.make("module:Env")`` would import
``module``) with numbers only; ``robot.xml`` must be self-contained MJCF, as cosil writes it: an
``<include>`` or any attribute naming a file or folder (a mesh, a texture) is refused, since
MuJoCo would read that file. A bundle this script accepts is one
``examples/run_exported_mujoco.py`` may then read.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

# isort: off
import cosil  # first: registers the cosil/* environments (and picks EGL without a display)

# isort: on
import gymnasium as gym
import numpy as np

from cosil.runs.files import UnreadableFile, npy_header, read_bytes  # no link, no FIFO waited on

FORMAT = "cosil-policy-1"
MAX_LAYERS, MAX_WIDTH, MAX_BYTES = 17, 1 << 16, 1 << 30
MAX_STEPS = (1 << 31) - 1


#: the MJCF attributes that name a file or folder MuJoCo reads (``<include>`` aside)
FILE_ATTRIBUTES = frozenset({
    "file", "fileback", "filedown", "filefront", "fileleft", "fileright", "fileup",
    "meshdir", "texturedir", "assetdir",
})  # fmt: skip


class BundleError(ValueError):
    """What is wrong with an export folder; the message names the file."""


def read_file(path: Path, limit: int) -> bytes:
    """The bytes of ``path``, a regular file of at most ``limit`` bytes, not a link."""
    try:
        return read_bytes(path, limit)
    except FileNotFoundError:
        raise BundleError(f"{path} does not exist; allowed: a folder cosil export wrote") from None
    except UnreadableFile as exc:
        raise BundleError(str(exc)) from None


def read_json(path: Path) -> dict[str, Any]:
    """The JSON object in ``path`` (at most 1 MiB, a regular file, not a link)."""
    data = read_file(path, 1 << 20)
    try:
        value = json.loads(data)
    except (ValueError, RecursionError) as exc:
        raise BundleError(f"{path}: not valid JSON ({str(exc)[:100]})") from None
    if not isinstance(value, dict):
        raise BundleError(f"{path}: not a JSON object")
    return value


def check_model(path: Path) -> None:
    """``robot.xml`` is self-contained MJCF (at most 16 MiB, a regular file, not a link): no
    element of it names another file for MuJoCo to read."""
    data = read_file(path, 16 << 20)
    try:
        root = ElementTree.fromstring(data)
    except ElementTree.ParseError as exc:
        raise BundleError(f"{path}: not valid XML ({exc})") from None
    for element in root.iter():
        named = [k for k in element.attrib if k in FILE_ATTRIBUTES]
        if element.tag == "include" or named:
            what = (
                f"<{element.tag} {named[0]}={element.attrib[named[0]]!r:.80}>"
                if named
                else (f"<include file={element.attrib.get('file', '')!r:.80}>")
            )
            raise BundleError(
                f"{path}: {what} names a file or folder for MuJoCo to read; allowed: "
                "self-contained MJCF, as cosil export writes it"
            )


def _size(v: Any, high: int) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= high


def _numbers(v: Any, n: int | None = None) -> bool:
    """A list of finite numbers (of ``n``)."""
    if not isinstance(v, list) or (n is not None and len(v) != n):
        return False
    return all(isinstance(x, int | float) and not isinstance(x, bool) for x in v) and all(
        map(math.isfinite, v)
    )


def layer_shapes(spec: dict[str, Any], where: Path) -> list[tuple[int, int]]:
    """The layers' kernel shapes, as ``policy.json`` declares them: ``kernel_i``/``bias_i``,
    ReLU between and none after the last, each output the next one's input."""
    layers = spec.get("layers")
    if not isinstance(layers, list) or not 2 <= len(layers) <= MAX_LAYERS:
        raise BundleError(f"{where}: layers = {layers!r:.60}; allowed: 2 to {MAX_LAYERS} layers")
    shapes = []
    for i, layer in enumerate(layers):
        activation = "relu" if i < len(layers) - 1 else "none"
        want = {"kernel": f"kernel_{i}", "bias": f"bias_{i}", "activation": activation}
        shape = layer.get("shape") if isinstance(layer, dict) else None
        ok = isinstance(shape, list) and len(shape) == 2 and all(_size(s, MAX_WIDTH) for s in shape)
        if not ok or any(layer.get(k) != v for k, v in want.items()):
            raise BundleError(
                f"{where}: layers[{i}] = {layer!r:.100}; allowed: {want} and a shape [IN, OUT] "
                f"of sizes 1 to {MAX_WIDTH}"
            )
        if shapes and shapes[-1][1] != shape[0]:
            raise BundleError(
                f"{where}: layers[{i}] takes {shape[0]}, layer {i - 1} gives {shapes[-1][1]}"
            )
        shapes.append((shape[0], shape[1]))
    output, width = spec.get("output"), shapes[-1][1]
    if width % 2 or not isinstance(output, dict) or output.get("mean") != [0, width // 2]:
        raise BundleError(f"{where}: output = {output!r:.80}; allowed: mean then log-std")
    return shapes


def read_weights(path: Path, shapes: dict[str, tuple[int, ...]]) -> dict[str, np.ndarray]:
    """The float32 arrays of ``shapes`` from the ``.npz`` at ``path``: each member's declared
    size and ``.npy`` header are checked before its data is read, and no pickle is ever loaded."""
    need = {name: 4 * math.prod(shape) for name, shape in shapes.items()}
    if sum(need.values()) > MAX_BYTES:
        raise BundleError(
            f"{path}: policy.json declares {sum(need.values())} bytes; allowed: {MAX_BYTES}"
        )
    data = read_file(path, sum(need.values()) + (1 << 20))
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
        return {name: _member(archive, name, shapes[name], need[name], path) for name in shapes}
    except BundleError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, NotImplementedError) as exc:
        raise BundleError(
            f"{path}: not the arrays policy.json declares ({str(exc)[:100]})"
        ) from None


def _member(
    archive: zipfile.ZipFile, name: str, shape: tuple[int, ...], nbytes: int, path: Path
) -> np.ndarray:
    try:
        info = archive.getinfo(f"{name}.npy")
    except KeyError:
        raise BundleError(f"{path}: no array {name}; policy.json lists it") from None
    if info.file_size > nbytes + 4096:  # what it would inflate to, before anything is
        raise BundleError(
            f"{path}: {name} declares {info.file_size} bytes; allowed: {nbytes} and a header"
        )
    with archive.open(info) as f:
        try:
            header = npy_header(f)
        except ValueError as exc:
            raise BundleError(f"{path}: {name} is {exc}") from None
        if header != (shape, False, np.dtype("<f4")):
            raise BundleError(
                f"{path}: {name} is {header[2]} {header[0]}; allowed: float32 {shape}"
            )
        data = f.read(nbytes + 1)
    array = np.frombuffer(data, "<f4")
    if array.size != math.prod(shape):
        raise BundleError(f"{path}: {name} holds {array.size} numbers; allowed: {shape}")
    if not np.isfinite(array).all():  # NaN actions would make the simulation NaN
        raise BundleError(f"{path}: {name} holds NaN or inf; allowed: finite numbers")
    return array.reshape(shape)


def load_policy(folder: Path) -> tuple[Callable[[np.ndarray], np.ndarray], tuple[int, int]]:
    """The exported policy as a function, observation -> action in [-1, 1], and the sizes of
    the observation it takes and the action it gives."""
    where = folder / "policy.json"
    spec = read_json(where)
    if spec.get("format") != FORMAT or spec.get("weights") != "policy.npz":
        raise BundleError(
            f"{where}: format, weights = {spec.get('format')!r:.40}, {spec.get('weights')!r:.60}; "
            f"allowed: {FORMAT}, policy.npz (the file beside it)"
        )
    shapes = layer_shapes(spec, where)
    wanted = {f"kernel_{i}": s for i, s in enumerate(shapes)} | {
        f"bias_{i}": s[1:] for i, s in enumerate(shapes)
    }
    weights = read_weights(folder / "policy.npz", wanted)
    layers = [(weights[f"kernel_{i}"], weights[f"bias_{i}"]) for i in range(len(shapes))]
    act_dim = shapes[-1][1] // 2

    def policy(obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, np.float32)
        for i, (kernel, bias) in enumerate(layers):
            x = x @ kernel + bias
            if i < len(layers) - 1:
                x = np.maximum(x, 0.0)  # ReLU between layers, none after the last
        return np.tanh(x[..., :act_dim])  # the deterministic action: tanh of the mean

    return policy, (shapes[0][0], act_dim)


def read_design(folder: Path) -> dict[str, Any]:
    """``design.json``'s robot, environment and design, checked: the environment is the robot's
    cosil one, its options and the design numbers only."""
    where = folder / "design.json"
    info = read_json(where)
    robot = info.get("robot")
    if not isinstance(robot, str) or robot not in cosil.envs.ROBOTS:
        raise BundleError(
            f"{where}: robot = {robot!r:.60}; allowed: one of {sorted(cosil.envs.ROBOTS)} "
            "(a robot of your own: --robot-module)"
        )
    env_id = cosil.envs.ROBOTS[robot].env_id
    kwargs = info.get("env_kwargs")
    checks = {
        "env_id": (info.get("env_id") == env_id, f"{env_id}, {robot}'s environment"),
        "env_kwargs": (
            isinstance(kwargs, dict)
            and list(kwargs) == ["design_bounds"]
            and _numbers(kwargs["design_bounds"], 2),
            '{"design_bounds": [LOW, HIGH]}',
        ),
        "max_episode_steps": (_size(info.get("max_episode_steps"), MAX_STEPS), f"1 to {MAX_STEPS}"),
        "design": (_numbers(info.get("design")), "a list of finite numbers"),
    }
    for name, (ok, allowed) in checks.items():
        if not ok:
            raise BundleError(f"{where}: {name} = {info.get(name)!r:.80}; allowed: {allowed}")
    return info


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="the folder cosil export wrote")
    parser.add_argument("--episodes", type=int, default=1, help="episodes to run (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first reset")
    parser.add_argument("--robot-module", default=None, help="module of a robot of your own")
    args = parser.parse_args(argv)
    if args.robot_module:
        cosil.envs.import_robot_modules([args.robot_module])
    try:
        run(args.folder, args.episodes, args.seed)
    except BundleError as exc:
        print(f"run_exported.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


def run(folder: Path, episodes: int, seed: int) -> None:
    info = read_design(folder)
    check_model(folder / "robot.xml")
    policy, policy_sizes = load_policy(folder)
    try:
        env = gym.make(
            info["env_id"], max_episode_steps=info["max_episode_steps"], **info["env_kwargs"]
        )
    except ValueError as exc:  # design_bounds the robot refuses: "must satisfy 0 < low < 1"
        raise BundleError(f"{folder / 'design.json'}: env_kwargs: {exc}") from None
    sizes = (env.observation_space.shape[0], env.action_space.shape[0])
    if policy_sizes != sizes:
        raise BundleError(
            f"{folder / 'policy.json'}: a policy of {policy_sizes[0]} observations and "
            f"{policy_sizes[1]} actions; {info['robot']} has {sizes[0]} and {sizes[1]}"
        )
    for episode in range(episodes):
        try:
            obs, _ = env.reset(seed=seed + episode, options={"design": info["design"]})
        except ValueError as exc:  # a design of the wrong width, or outside the robot's box
            raise BundleError(f"{folder / 'design.json'}: design: {exc}") from None
        total, steps, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total, steps, done = total + float(reward), steps + 1, terminated or truncated
        print(f"episode {episode}: return {total:.2f} ({steps} steps)")
    env.close()


if __name__ == "__main__":
    if code := main():  # success returns: a caller's runpy.run_path goes on
        sys.exit(code)
