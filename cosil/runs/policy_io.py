"""Saving each design's trained policy, and loading one back as a plain function."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from cosil.agents import SACConfig, act
from cosil.agents.networks import GaussianPolicy
from cosil.runs.checkpoint import load_tree, save_tree
from cosil.runs.files import HeldDir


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


def load_policy(run_dir: str | Path, design_id: int) -> Callable[[np.ndarray], np.ndarray]:
    """The deterministic policy of design ``design_id``: observation -> action in [-1, 1]."""
    path = policy_path(run_dir, design_id)
    if not path.exists():
        raise ValueError(f"no policy for design {design_id}: {path} does not exist")
    tree = load_tree(path)
    if not isinstance(tree, dict) or not {"policy", "hidden", "act_dim"} <= set(tree):
        raise ValueError(f"{path} is not a cosil policy file (needs policy, hidden, act_dim)")
    hidden, act_dim = _sizes(tree, path)
    obs_dim = _check_params(tree["policy"], hidden, act_dim, path)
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


_MAX_WIDTH = 1 << 16  # far above any network cosil trains; bounds what a file makes us build


def _sizes(tree: dict, path: Path) -> tuple[tuple[int, ...], int]:
    hidden, act_dim = tree["hidden"], tree["act_dim"]

    def size(v: object) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= _MAX_WIDTH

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
    return np.asarray(load_tree(policy_path(run_dir, design_id))["design"], np.float64)
