"""Saving each design's trained policy, and loading one back as a plain function."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from cosil.agents import SACConfig, act
from cosil.runs.checkpoint import load_tree, save_tree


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
    path.parent.mkdir(parents=True, exist_ok=True)
    params = jax.tree_util.tree_map(np.asarray, policy)
    tree = {
        "policy": params,
        "hidden": list(hidden),
        "act_dim": int(act_dim),
        "design": np.asarray(design),
    }
    save_tree(path, tree)
    return path


def load_policy(run_dir: str | Path, design_id: int) -> Callable[[np.ndarray], np.ndarray]:
    """The deterministic policy of design ``design_id``: observation -> action in [-1, 1]."""
    path = policy_path(run_dir, design_id)
    if not path.exists():
        raise ValueError(f"no policy for design {design_id}: {path} does not exist")
    tree = load_tree(path)
    if not isinstance(tree, dict) or not {"policy", "hidden", "act_dim"} <= set(tree):
        raise ValueError(f"{path} is not a cosil policy file (needs policy, hidden, act_dim)")
    params = jax.tree_util.tree_map(jnp.asarray, tree["policy"])
    config = SACConfig(hidden_sizes=tuple(int(h) for h in tree["hidden"]))
    act_dim = int(tree["act_dim"])
    key = jnp.zeros(2, jnp.uint32)

    def policy(obs: np.ndarray) -> np.ndarray:
        obs = jnp.asarray(obs, jnp.float32)
        action = act(params, obs, key, config, deterministic=True, act_dim=act_dim)
        return np.asarray(action, np.float64)

    return policy


def policy_design(run_dir: str | Path, design_id: int) -> np.ndarray:
    """The design a saved policy was trained on."""
    return np.asarray(load_tree(policy_path(run_dir, design_id))["design"], np.float64)
