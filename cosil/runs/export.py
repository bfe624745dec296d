"""A design and its trained policy, taken out of a run: files any MuJoCo and numpy user reads.

``export_design`` writes four files into one folder:

* ``robot.xml``: the environment's model at the design (:mod:`cosil.runs.mjcf`), with the
  design's start state as the keyframe ``start``;
* ``design.json``: robot, Gymnasium id and options, design vector and parameter names, the
  run (its folder's name and, from its ``meta.json``, when and with which code it ran; no
  path, host or command line: a bundle is shared), design id and score;
* ``policy.npz``: the policy network's weights as plain arrays (``allow_pickle=False``);
* ``policy.json``: how to compute an action from them (layer order, activations, the output's
  split into mean and log-std, the squashing) and the observation's layout.

:class:`NumpyPolicy` is the same policy in numpy alone, with the ``predict`` of
Stable-Baselines3. Reading a run uses its readers (no pickle, no link followed; the policy
through :mod:`cosil.runs.policy_io`, as ``cosil video`` reads it), and every
value of the run that reaches the files is checked first (a design MuJoCo cannot build, weights
that are not finite numbers, a ``config.json`` field of the wrong type are each one error naming
the file); the folder is written whole (:mod:`cosil.runs.outdir`): an earlier export is
replaced in one step, or left as it was when the export fails.
"""

from __future__ import annotations

import io
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import cosil.envs
from cosil.envs.base import PAPER_DESIGN_BOUNDS
from cosil.envs.observation import AFTER_STEP, observe
from cosil.runs import outdir
from cosil.runs.files import read_json
from cosil.runs.mjcf import START_KEY, exact_mjcf
from cosil.runs.policy_io import (
    check_policy,
    layers,
    one_line,
    policy_path,
    read_tree,
    run_config,
    trained_design,
)

#: The files an export folder holds; a folder with anything else in it is not overwritten.
EXPORT_FILES = ("robot.xml", "design.json", "policy.npz", "policy.json")
FORMAT = "cosil-policy-1"


@dataclass(frozen=True)
class NumpyPolicy:
    """A trained policy as numpy arrays: ``tanh`` of the mean of a ReLU MLP's Gaussian.

    ``predict(obs)`` returns ``(action, None)`` as Stable-Baselines3's does (the ``None`` is
    its recurrent state); ``policy(obs)`` returns the action alone. ``obs`` is one observation
    ``(obs_dim,)`` or a batch ``(B, obs_dim)``, the environment's, design included.
    """

    kernels: tuple[NDArray[np.float32], ...]
    biases: tuple[NDArray[np.float32], ...]
    log_std_min: float = -20.0
    log_std_max: float = 2.0
    #: the design it was trained on (as its policy file records it)
    design: NDArray[np.float64] | None = field(default=None, compare=False)
    rng: np.random.Generator = field(default_factory=np.random.default_rng, compare=False)

    @property
    def obs_dim(self) -> int:
        return int(self.kernels[0].shape[0])

    @property
    def act_dim(self) -> int:
        return int(self.kernels[-1].shape[1]) // 2

    def distribution(self, obs: Any) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """The pre-tanh Gaussian's mean and log-std for ``obs``."""
        x = np.asarray(obs, np.float32)
        if x.shape[-1:] != (self.obs_dim,) or x.ndim > 2:
            raise ValueError(
                f"observation shape {x.shape}; allowed: ({self.obs_dim},) or (B, {self.obs_dim})"
            )
        for i, (kernel, bias) in enumerate(zip(self.kernels, self.biases, strict=True)):
            x = x @ kernel + bias
            if i < len(self.kernels) - 1:
                x = np.maximum(x, 0.0)
        mean, log_std = x[..., : self.act_dim], x[..., self.act_dim :]
        return mean, np.clip(log_std, self.log_std_min, self.log_std_max)

    def __call__(self, obs: Any, deterministic: bool = True) -> NDArray[np.float32]:
        mean, log_std = self.distribution(obs)
        if deterministic:
            return np.tanh(mean)
        noise = self.rng.standard_normal(mean.shape).astype(np.float32)
        return np.tanh(mean + np.exp(log_std) * noise)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        """Stable-Baselines3's ``predict``: ``(action, None)``; actions lie in [-1, 1]."""
        return self(observation, deterministic), None


def numpy_policy(tree: Any, path: Path, config: Mapping[str, Any]) -> NumpyPolicy:
    """The policy in ``tree`` (read from ``path``) as numpy, its layers checked
    (:func:`cosil.runs.policy_io.layers`); ``config``: the run's, checked."""
    kernels, biases = layers(tree, path)
    std = [float(config.get(k, d)) for k, d in (("log_std_min", -20.0), ("log_std_max", 2.0))]
    return NumpyPolicy(kernels, biases, std[0], std[1], trained_design(tree, path))


def read_policy(run_dir: str | Path, design_id: int, config: Mapping[str, Any]) -> NumpyPolicy:
    """The policy trained on design ``design_id`` of ``run_dir`` (its ``config.json`` is
    ``config``), checked layer by layer; a ``ValueError`` names the file and what is wrong."""
    config = run_config(run_dir, config)
    return numpy_policy(read_tree(run_dir, design_id), policy_path(run_dir, design_id), config)


def check_design(which: Any, name: str = "design") -> str | int:
    """``which`` as a design choice: best, last or a design id (an integer >= 0, or its
    digits); else a ``ValueError`` naming ``name``, the value and what is allowed."""
    if isinstance(which, str) and which in ("best", "last"):
        return which
    if isinstance(which, str) and which.isascii() and which.isdigit():
        return int(which)
    if isinstance(which, int | np.integer) and not isinstance(which, bool) and which >= 0:
        return int(which)
    raise ValueError(f"{name} {which!r:.40}; allowed: best, last or a design id (0, 1, ...)")


def run_policy(
    run_dir: str | Path, design_id: int, design: Any, config: Any
) -> tuple[cosil.envs.CoDesignEnv, NumpyPolicy]:
    """The run's environment set to design ``design_id`` (vector ``design``, as designs.jsonl
    records it) and the policy trained on it, each checked against the other
    (:func:`cosil.runs.policy_io.check_policy`, as ``cosil video`` reads it)."""
    config = run_config(run_dir, config)
    tree = read_tree(run_dir, design_id)
    env = check_policy(run_dir, design_id, tree, config, design)
    return env, numpy_policy(tree, policy_path(run_dir, design_id), config)


def check_out(out: str | os.PathLike[str], run_dir: str | os.PathLike[str] | None = None) -> Path:
    """``--out`` checked before any work: a new folder in an existing one, an empty folder or
    an earlier export (only its four files, each a plain file), never a link, never inside the
    run ``run_dir``."""
    return outdir.check_out(out, EXPORT_FILES, inside=run_dir)


def export_design(
    run_dir: str | Path, design_id: int, design: Any, score: float, out: str | Path
) -> Path:
    """Write design ``design_id`` of ``run_dir`` (vector ``design``, score ``score``) and its
    policy to the folder ``out`` (see the module's docstring); returns ``out``."""
    run_dir, out = Path(run_dir), check_out(out, run_dir)
    if isinstance(score, bool) or not isinstance(score, int | float) or not math.isfinite(score):
        raise ValueError(f"{run_dir}/designs.jsonl: design {design_id} has score {score!r:.40}")
    config = run_config(run_dir, read_json(run_dir / "config.json"))
    env, policy = run_policy(run_dir, design_id, design, config)
    try:
        xml = exact_mjcf(env)
    except ValueError as exc:  # "mass and inertia of moving bodies must be larger than ..."
        where = f"{run_dir}/designs.jsonl: design {design_id}"
        raise ValueError(
            f"{where}: MuJoCo cannot write {env.robot} at it ({one_line(exc)})"
        ) from None
    files = {  # every byte made before the folder is touched
        "robot.xml": xml.encode(),
        "policy.npz": _npz(policy),
        "policy.json": _json(_policy_info(env, policy)),
        "design.json": _json(_design_info(env, config, run_dir, design_id, score)),
    }
    return outdir.write_folder(out, files)


def _json(obj: Any) -> bytes:
    return (json.dumps(obj, indent=2, allow_nan=False) + "\n").encode()


def _npz(policy: NumpyPolicy) -> bytes:
    arrays = {f"kernel_{i}": k for i, k in enumerate(policy.kernels)}
    arrays |= {f"bias_{i}": b for i, b in enumerate(policy.biases)}
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _design_info(
    env: cosil.envs.CoDesignEnv, config: Mapping[str, Any], run_dir: Path, did: int, score: float
) -> dict[str, Any]:
    entry = cosil.envs.ROBOTS[env.robot]
    return {
        "robot": env.robot,
        "env_id": entry.env_id,
        "env_kwargs": {"design_bounds": list(config.get("design_bounds", PAPER_DESIGN_BOUNDS))},
        "max_episode_steps": config.get("max_episode_steps", entry.max_episode_steps),
        "design": env.design.tolist(),
        "design_names": list(env.design_names),
        "design_id": did,
        "score": float(score),
        "score_is": (
            f"the mean return of this design's best {config.get('score_top_fraction', 0.2):.0%} "
            "of training episodes (the paper's score; the stochastic policy while it learned), "
            "not what the deterministic policy returns"
        ),
        "run": Path(os.path.abspath(run_dir)).name,  # its name: a path would tell whose disk
        "run_provenance": _provenance(run_dir),
        "method": config.get("method"),
        "seed": config.get("seed"),
        "cosil_version": cosil.__version__,
        "model": "robot.xml",
        "start_keyframe": START_KEY,
        "frame_skip": env.frame_skip,
        "timestep": env.model.opt.timestep,
    }


def _provenance(run_dir: Path) -> dict[str, str]:
    """When and with which code the run ran, from its ``meta.json``: best effort (the file is
    optional, an export needs nothing in it), and never its host, command line or paths (a
    bundle is shared)."""
    try:
        meta = read_json(run_dir / "meta.json")
    except (OSError, ValueError):  # missing, a link, a FIFO, too big, not JSON
        return {}
    meta = meta if isinstance(meta, dict) else {}
    git = meta.get("git") if isinstance(meta.get("git"), dict) else {}
    found = {k: meta.get(k) for k in ("start_time", "cosil_version")} | {
        "commit": git.get("commit")
    }
    return {
        k: v for k, v in found.items() if isinstance(v, str) and v.isprintable() and len(v) <= 64
    }


def _policy_info(env: cosil.envs.CoDesignEnv, policy: NumpyPolicy) -> dict[str, Any]:
    n = len(policy.kernels)
    layout, start = [], 0
    sources = [p.recipe() for p in env.obs_parts] + [{"from": "design.json's design"}]
    # Declared, and what the robot observes (a subclass may override _robot_obs instead).
    declared = len(sources) == len(env.observation_structure) and np.array_equal(
        observe(env.data, env.obs_parts), env._robot_obs()
    )
    for i, (name, size) in enumerate(env.observation_structure.items()):
        source = sources[i] if declared else None
        layout.append({"name": name, "start": start, "size": size, "source": source})
        start += size
    stale = sorted({p.field for p in env.obs_parts} & AFTER_STEP) if declared else []
    return {
        "format": FORMAT,
        "weights": "policy.npz",
        "dtype": "float32",
        "layers": [
            {
                "kernel": f"kernel_{i}",
                "bias": f"bias_{i}",
                "shape": list(policy.kernels[i].shape),
                "activation": "relu" if i < n - 1 else "none",
            }
            for i in range(n)
        ],
        "forward": "x = obs; for each layer: x = activation(x @ kernel + bias)",
        "output": {
            "mean": [0, policy.act_dim],
            "log_std": [policy.act_dim, 2 * policy.act_dim],
            "log_std_clip": [policy.log_std_min, policy.log_std_max],
        },
        "action": {
            "deterministic": "tanh(mean)",
            "stochastic": "tanh(mean + exp(log_std) * normal(0, 1))",
            "size": policy.act_dim,
            "to_env": "passed to env.step as is (in [-1, 1]); MuJoCo clamps each actuator's "
            "control to its ctrlrange",
            "ctrlrange": env.model.actuator_ctrlrange.tolist(),
        },
        "observation": {
            "size": policy.obs_dim,
            "layout": layout,
            "design_at": [layout[-1]["start"], policy.obs_dim],
            "normaliser": None,
            "note": "the environment's observation, raw (no normaliser): the robot's state "
            "followed by the design vector, as the policy was trained on it",
            "from_mujoco": (
                "each part's source: MjData.<field>[rows_from:] flattened row by row, clipped "
                "to [-clip, clip] where clip is not null, read after the frame_skip mj_step "
                "calls of an env step (after mj_forward at a reset), then after_step's calls"
                if declared
                else "not declared by this robot (it overrides _robot_obs): build it with "
                "the robot's cosil environment"
            ),
            # mj_step leaves these stale (e.g. Humanoid's contact forces cfrc_ext)
            "after_step": ["mj_rnePostConstraint"] if stale else [],
        },
    }
