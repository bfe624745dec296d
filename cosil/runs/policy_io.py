"""Saving each design's trained policy, and loading one back, checked against its run.

Every reader of a policy (``cosil video``, ``cosil export``, ``cosil.load_policy``) goes
through :func:`read_tree` and :func:`check_policy`: the file is read as data
(:func:`cosil.runs.checkpoint.load_tree`: no pickle, no link followed, no wait on a FIFO) from
the run's own ``policies/`` folder (a link there is refused), and the network is checked before
it is used: float32 layers that chain, finite weights, and the run's robot (observation and
action sizes), hidden sizes and design as its ``config.json`` says. Each failure is one
``ValueError`` naming the file, the value and what is allowed.
"""

from __future__ import annotations

import math
import os
import stat
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import cosil.envs
from cosil.agents import SACConfig, act
from cosil.agents.networks import GaussianPolicy
from cosil.coadapt.validate import METHODS
from cosil.envs.base import PAPER_DESIGN_BOUNDS
from cosil.runs.atomic import RunDirError, describe_os_error
from cosil.runs.checkpoint import load_tree, save_tree
from cosil.runs.files import HeldDir, open_dir, read_json

_MAX_LAYERS = 16
_MAX_WIDTH = 1 << 16  # far above any network cosil trains; bounds what a file makes us build
_MAX_STEPS = (1 << 31) - 1  # an episode's steps: a C int in MuJoCo

Layers = tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]


def policy_path(run_dir: str | Path, design_id: int) -> Path:
    return Path(run_dir) / "policies" / f"design-{design_id:04d}.cosil"


def save_policy(
    run_dir: str | Path,
    design_id: int,
    policy: dict,
    hidden: tuple[int, ...],
    design: np.ndarray,
    *,
    act_dim: int,
) -> Path:
    """Write the policy trained on design ``design_id`` (atomically)."""
    path = policy_path(run_dir, design_id)
    held = HeldDir(path.parent, create=True)  # a link under policies/ is refused
    params = jax.tree_util.tree_map(np.asarray, policy)
    tree = {
        "policy": params,
        "hidden": list(hidden),
        "act_dim": int(act_dim),
        "design": np.asarray(design),
    }
    try:
        save_tree(path, tree, dir_fd=held.check())
    finally:
        held.close()
    return path


def _kind(mode: int) -> str:
    kinds = {stat.S_ISLNK: "a symbolic link", stat.S_ISDIR: "a folder", stat.S_ISFIFO: "a FIFO"}
    kinds[stat.S_ISREG] = "a file"
    return next((what for test, what in kinds.items() if test(mode)), "a device or socket")


def read_tree(run_dir: str | Path, design_id: int) -> Any:
    """The stored tree of design ``design_id``'s policy: ``policies/`` a folder of the run's
    own and the policy a plain file in it, neither a link (``lstat``, for a clear message; then
    the folder is opened without following a link and the file read through that descriptor,
    without following one or waiting on a FIFO, so a swap after the look is refused too)."""
    path = policy_path(run_dir, design_id)
    for part, is_kind, allowed in (
        (path.parent, stat.S_ISDIR, "the run's own policies folder"),
        (path, stat.S_ISREG, "the policy file the run saved, a plain file"),
    ):
        try:
            mode = os.lstat(part).st_mode
        except FileNotFoundError:
            raise ValueError(f"no policy for design {design_id}: {path} does not exist") from None
        except OSError as exc:
            raise ValueError(f"cannot read {part}: {describe_os_error(exc)}") from None
        if not is_kind(mode):
            why = " (cosil never reads a run's files through links)" if stat.S_ISLNK(mode) else ""
            raise ValueError(f"{part} is {_kind(mode)}; allowed: {allowed}{why}")
    try:
        folder = open_dir(path.parent)  # no link: a swap since the look is refused
    except RunDirError as exc:
        raise ValueError(str(exc)) from None
    try:
        return load_tree(path, dir_fd=folder)
    except FileNotFoundError:  # removed since the look
        raise ValueError(f"no policy for design {design_id}: {path} does not exist") from None
    finally:
        os.close(folder)


def layers(tree: Any, path: Path) -> Layers:
    """The kernels and biases of the policy network in ``tree``, checked: float32 layers that
    chain, each kernel ``(in, out)`` with a bias ``(out,)``, the last ``out`` even (mean and
    log-std), finite numbers (a NaN weight is a NaN action, then NaN physics)."""
    try:
        dense = tree["policy"]["params"]["MLP_0"]
        names = [f"Dense_{i}" for i in range(len(dense))]
        if sorted(dense) != sorted(names) or not 2 <= len(names) <= _MAX_LAYERS + 1:
            raise KeyError(sorted(dense))
        kernels = tuple(np.asarray(dense[n]["kernel"]) for n in names)
        biases = tuple(np.asarray(dense[n]["bias"]) for n in names)
    except (KeyError, TypeError) as exc:
        raise ValueError(
            f"{path}: not a cosil policy (policy/params/MLP_0/Dense_i: {exc})"
        ) from None
    width = kernels[0].shape[0] if kernels[0].ndim == 2 else 0
    for i, (k, b) in enumerate(zip(kernels, biases, strict=True)):
        ok = k.dtype == np.float32 == b.dtype and k.ndim == 2 and b.shape == k.shape[1:]
        if not ok or k.shape[0] != width or not 1 <= k.shape[1] <= _MAX_WIDTH:
            raise ValueError(
                f"{path}: layer Dense_{i} has kernel {k.shape} {k.dtype} and bias {b.shape} "
                f"{b.dtype}; allowed: float32 ({width}, n) and (n,), n in [1, {_MAX_WIDTH}]"
            )
        if not (np.isfinite(k).all() and np.isfinite(b).all()):
            raise ValueError(f"{path}: layer Dense_{i} holds NaN or inf; allowed: finite numbers")
        width = k.shape[1]
    if width % 2:
        raise ValueError(f"{path}: the output has {width} numbers; allowed: 2 x the action size")
    return kernels, biases


def trained_design(tree: Any, path: Path) -> np.ndarray:
    """The design the policy in ``tree`` was trained on, as its file records it."""
    design = tree.get("design") if isinstance(tree, dict) else None
    ok = isinstance(design, np.ndarray) and design.ndim == 1 and design.dtype.kind == "f"
    if not (ok and np.isfinite(design).all()):
        raise ValueError(
            f"{path}: design = {design!r:.80}; allowed: the design it was trained on, a vector "
            "of finite floats"
        )
    return design.astype(np.float64)


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _whole(v: Any, low: int, high: int) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and low <= v <= high


def _widths(v: Any) -> bool:
    return (
        isinstance(v, list)
        and 1 <= len(v) <= _MAX_LAYERS
        and all(_whole(w, 1, _MAX_WIDTH) for w in v)
    )


def run_config(run_dir: str | Path, config: Any) -> dict[str, Any]:
    """The fields of a run's ``config.json`` that a policy's readers use, checked (an export's
    ``design.json`` holds some, ``examples/run_exported.py`` passes them to ``gym.make``)."""
    where = f"{run_dir}/config.json"
    if not isinstance(config, dict):
        raise ValueError(f"{where}: not a JSON object")
    checks = {  # field: (allowed, what is allowed)
        "max_episode_steps": (lambda v: _whole(v, 1, _MAX_STEPS), f"1 to {_MAX_STEPS} steps"),
        "method": (lambda v: v in METHODS, f"one of {list(METHODS)}"),
        "seed": (lambda v: v is None or _whole(v, -(1 << 63), (1 << 63) - 1), "an integer"),
        "hidden_sizes": (_widths, f"1 to {_MAX_LAYERS} layer widths, each 1 to {_MAX_WIDTH}"),
    }
    for name, (allowed, text) in checks.items():
        if name in config and not allowed(config[name]):
            raise ValueError(f"{where}: {name} = {config[name]!r:.80}; allowed: {text}")
    std = [config.get(k, d) for k, d in (("log_std_min", -20.0), ("log_std_max", 2.0))]
    if not all(_finite(v) for v in std) or std[0] > std[1]:
        raise ValueError(f"{where}: log_std_min, log_std_max = {std}; allowed: numbers, min <= max")
    return config


def run_env(run_dir: str | Path, config: Mapping[str, Any]) -> cosil.envs.CoDesignEnv:
    """The (unwrapped) environment a run trained in: its robot and design box."""
    robot = config.get("robot")
    if not isinstance(robot, str):
        raise ValueError(f"{run_dir}/config.json: robot = {robot!r:.80}; allowed: a robot's name")
    box = config.get("design_bounds", list(PAPER_DESIGN_BOUNDS))
    if not (isinstance(box, list) and len(box) == 2 and all(_finite(v) for v in box)):
        raise ValueError(
            f"{run_dir}/config.json: design_bounds = {box!r:.80}; allowed: [LOW, HIGH]"
        )
    try:
        return cosil.envs.make(robot, design_bounds=tuple(box)).unwrapped
    except ValueError as exc:
        raise ValueError(f"{run_dir}/config.json: {exc}") from None


def check_policy(
    run_dir: str | Path, design_id: int, tree: Any, config: Any, design: Any = None
) -> cosil.envs.CoDesignEnv:
    """The run's environment set to design ``design_id``, its policy ``tree`` checked against
    the run: its layers (:func:`layers`), the robot's observation and action sizes, the
    config's hidden sizes, and the design it was trained on against ``design``, the vector
    designs.jsonl records (``None``: the file's own design, checked against the design box)."""
    config, path = run_config(run_dir, config), policy_path(run_dir, design_id)
    env = run_env(run_dir, config)
    kernels, _ = layers(tree, path)
    trained = trained_design(tree, path)
    where = f"{run_dir}/designs.jsonl: design {design_id}" if design is not None else str(path)
    try:
        xi = env.validate_design(trained if design is None else design)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    if design is not None and not np.array_equal(trained, xi):
        raise ValueError(
            f"{path} was trained on design {trained.tolist()}, designs.jsonl records "
            f"{xi.tolist()} for design {design_id}"
        )
    dims = (env.observation_space.shape[0], env.action_space.shape[0])
    if (kernels[0].shape[0], kernels[-1].shape[1] // 2) != dims:
        raise ValueError(
            f"{path}: a policy of {kernels[0].shape[0]} observations and "
            f"{kernels[-1].shape[1] // 2} actions; {env.robot} has {dims[0]} and {dims[1]}"
        )
    hidden = [k.shape[1] for k in kernels[:-1]]
    if hidden != config.get("hidden_sizes", hidden):
        raise ValueError(
            f"{path}: hidden layers {hidden}; {run_dir}/config.json has hidden_sizes "
            f"{config['hidden_sizes']}: the file is not this run's policy"
        )
    try:
        env.set_design(xi)
    except ValueError as exc:  # MuJoCo's compiler: "size 1 must be positive in geom"
        raise ValueError(
            f"{where}: MuJoCo cannot build {env.robot} at it ({one_line(exc)})"
        ) from None
    return env


def one_line(exc: Exception) -> str:
    """MuJoCo's message on one line (its compiler adds the element on a second)."""
    return " ".join(str(exc).split())[:300]


def load_policy(run_dir: str | Path, design_id: int) -> Callable[[np.ndarray], np.ndarray]:
    """The deterministic policy of design ``design_id``: observation -> action in [-1, 1].
    In a run (a ``config.json`` beside ``policies/``) it is checked against the run as
    :func:`check_policy` says; a policy file elsewhere only as a network of finite weights."""
    path = policy_path(run_dir, design_id)
    tree = read_tree(run_dir, design_id)
    if not isinstance(tree, dict) or not {"policy", "hidden", "act_dim"} <= set(tree):
        raise ValueError(f"{path} is not a cosil policy file (needs policy, hidden, act_dim)")
    hidden, act_dim = _sizes(tree, path)
    obs_dim = _check_params(tree["policy"], hidden, act_dim, path)
    layers(tree, path)  # finite weights
    config_path = Path(run_dir) / "config.json"
    if os.path.lexists(config_path):  # its reader refuses a link, a FIFO, a huge file
        check_policy(run_dir, design_id, tree, read_json(config_path)).close()
    params = jax.tree_util.tree_map(jnp.asarray, tree["policy"])
    config = SACConfig(hidden_sizes=hidden)
    key = jnp.zeros(2, jnp.uint32)

    def policy(obs: np.ndarray) -> np.ndarray:
        if np.shape(obs)[-1:] != (obs_dim,):
            raise ValueError(
                f"{path}: the policy takes observations of {obs_dim} numbers, the robot gives "
                f"{np.shape(obs)[-1:] or 'a scalar'}: the file is not this robot's policy"
            )
        obs = jnp.asarray(obs, jnp.float32)
        action = act(params, obs, key, config, deterministic=True, act_dim=act_dim)
        return np.asarray(action, np.float64)

    return policy


def _sizes(tree: dict, path: Path) -> tuple[tuple[int, ...], int]:
    hidden, act_dim = tree["hidden"], tree["act_dim"]

    def size(v: object) -> bool:
        return _whole(v, 1, _MAX_WIDTH)

    if not isinstance(hidden, list) or not 1 <= len(hidden) <= 16 or not all(map(size, hidden)):
        raise ValueError(f"{path}: hidden = {hidden!r:.80}; allowed: 1 to 16 layer widths >= 1")
    if not size(act_dim):
        raise ValueError(f"{path}: act_dim = {act_dim!r:.80}; allowed: an integer >= 1")
    return tuple(hidden), act_dim


def _leaves(params: object) -> list[tuple[str, tuple, str]]:
    flat = jax.tree_util.tree_flatten_with_path(params)[0]
    return [
        (
            jax.tree_util.keystr(k),
            np.shape(v),
            str(getattr(v, "dtype", None) or np.asarray(v).dtype),
        )
        for k, v in flat
    ]


def _check_params(params: object, hidden: tuple[int, ...], act_dim: int, path: Path) -> int:
    """``params`` must be the policy network's: the same layers, shapes and dtypes as a
    freshly built one (the observation width read from the first layer, and returned)."""
    have = _leaves(params)
    first = [shape for _, shape, _ in have if len(shape) == 2]
    obs_dim = first[0][0] if first else 1
    net = GaussianPolicy(hidden, act_dim)
    shapes = jax.eval_shape(net.init, jax.random.key(0), jax.ShapeDtypeStruct((obs_dim,), "f4"))
    want = _leaves(shapes)
    if have != want:
        raise ValueError(
            f"{path}: its policy parameters are not those of a policy network with hidden "
            f"sizes {list(hidden)} and {act_dim} actions (has {len(have)} arrays, needs "
            f"{len(want)}; first difference: "
            f"{next((h for h, w in zip(have, want, strict=False) if h != w), '(count)')})"
        )
    return int(obs_dim)


def policy_design(run_dir: str | Path, design_id: int) -> np.ndarray:
    """The design a saved policy was trained on."""
    return trained_design(read_tree(run_dir, design_id), policy_path(run_dir, design_id))
