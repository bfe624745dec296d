"""Validation of a co-design config by its flat names: each error names the field, the value
and what is allowed (the components check themselves too, but in their own names)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from cosil.coadapt.fields import Leaf, type_error

METHODS = ("cosil", "cosil-no-update", "coadapt", "coil")
AT_LEAST_0 = (
    "designs", "bootstrap_designs", "random_steps", "pop_updates", "expert_episodes",
    "sail_pretrain_updates", "seed", "alpha", "q_weight_decay", "sail_weight_decay",
    "sail_gp_lambda", "prior_weight", "pso_c1", "pso_c2", "pso_w", "pso_velocity_init",
)  # fmt: skip
AT_LEAST_1 = (
    "episodes_per_design", "max_episode_steps", "updates_per_step", "update_every", "demos",
    "demo_update_every", "demo_candidates", "sail_batch_size", "batch_size", "pso_particles",
    "pso_iterations", "cmaes_iterations", "random_samples", "random_chunk", "start_states",
)  # fmt: skip
IN_0_1 = ("omega", "omega_opt", "demo_update_fraction", "individual_p_fraction")
POSITIVE = (
    "lr", "sail_lr", "checkpoint_minutes", "rl_reward_scale", "reward_norm_scale",
    "reward_norm_eps",
)  # fmt: skip
FINITE = ("reward_norm_shift", "sail_reward_offset", "log_std_min", "log_std_max")
LAYERS = ("hidden_sizes", "sail_hidden_sizes", "sail_prior_hidden_sizes")


def validate(values: dict[str, Any], leaves: Sequence[Leaf]) -> None:
    """Raise ``ValueError`` for the first field of ``values`` (every leaf's flat name) that is
    not allowed."""

    def need(ok: bool, name: str, allowed: str) -> None:
        if not ok:
            raise ValueError(f"{name} = {values[name]!r} is not allowed; {allowed}")

    for leaf in leaves:
        reason = type_error(leaf, values[leaf.name])
        need(reason is None, leaf.name, str(reason))
        _sane_number(values[leaf.name], leaf.name, need)
    _ranges(values, need)
    _method(values, need)
    _design_sequence(values, need)


def _sane_number(x: Any, name: str, need: Any) -> None:
    """No field is inf/nan, and no integer is so large that numpy or JAX overflow on it."""
    items = x if isinstance(x, tuple | list) else (x,)
    for item in items:
        if isinstance(item, float):
            need(math.isfinite(item), name, "it must be a finite number")
        elif isinstance(item, int) and not isinstance(item, bool):
            need(abs(item) < 2**53, name, "it must be below 2**53")


def _design_sequence(v: dict[str, Any], need: Any) -> None:
    """Replayed designs: enough for every design after the bootstrap, each a design of the
    robot inside its box, and no random designs interleaved."""
    sequence = v["design_sequence"]
    if not sequence:
        return
    allowed = f"{v['designs']} designs (designs) are replayed"
    need(len(sequence) >= v["designs"], "design_sequence", f"it needs at least {allowed}")
    need(not v["alternate_random"], "alternate_random", "no random designs with a sequence")
    space = _robot_class(v["robot"])().design_space
    for i, design in enumerate(sequence):
        ok = len(design) == space.shape[0] and all(map(math.isfinite, design))
        ok = ok and bool(space.contains(np.asarray(design, space.dtype)))
        need(
            ok,
            "design_sequence",
            f"design {i} = {list(design)} must be {space.shape[0]} finite numbers in "
            f"[{space.low.tolist()}, {space.high.tolist()}] for {v['robot']}",
        )


def _finite(x: Any) -> bool:
    return x is not None and math.isfinite(x)


def _ranges(v: dict[str, Any], need: Any) -> None:
    for name in AT_LEAST_0:
        need(v[name] >= 0, name, "it must be >= 0")
    for name in AT_LEAST_1:
        need(v[name] >= 1, name, "it must be >= 1")
    for name in IN_0_1:
        need(0.0 <= v[name] <= 1.0, name, "it must be in [0, 1]")
    for name in POSITIVE:
        need(v[name] > 0, name, "it must be > 0")
    for name in FINITE:
        need(_finite(v[name]), name, "it must be a finite number")
    for name in LAYERS:
        need(len(v[name]) > 0 and min(v[name]) >= 1, name, "positive layer sizes")
    need(0.0 < v["score_top_fraction"] <= 1.0, "score_top_fraction", "it must be in (0, 1]")
    need(0.0 < v["cmaes_sigma0"] <= 1.0, "cmaes_sigma0", "it must be in (0, 1]")
    need(0.0 < v["tau"] <= 1.0, "tau", "it must be in (0, 1]")
    need(v["seed"] < 2**32, "seed", "it must be in [0, 2**32)")
    need(0.0 <= v["gamma"] < 1.0, "gamma", "it must be in [0, 1)")
    need(all(0 <= b < 1 for b in v["sail_betas"]), "sail_betas", "two numbers in [0, 1)")
    need(v["log_std_min"] < v["log_std_max"], "log_std_min", "it must be < log_std_max")
    clip, pop, entropy = v["grad_clip_norm"], v["cmaes_population"], v["target_entropy"]
    need(clip is None or clip > 0, "grad_clip_norm", "it must be > 0 (none: off)")
    need(pop is None or pop >= 2, "cmaes_population", "it must be >= 2 (none: cma's default)")
    need(entropy is None or _finite(entropy), "target_entropy", "a finite number or none")
    need(v["buffer_capacity"] >= v["batch_size"], "buffer_capacity", "it must be >= batch_size")


def _method(v: dict[str, Any], need: Any) -> None:
    from cosil.envs import ROBOTS

    need(v["robot"] in ROBOTS, "robot", f"choose one of {sorted(ROBOTS)}")
    need(v["method"] in METHODS, "method", f"choose one of {list(METHODS)}")
    method, omega = v["method"], v["omega"]
    if method == "coadapt":
        need(omega == 0 and v["omega_opt"] == 0, "omega", "method coadapt uses omega = 0")
    elif method == "coil":
        need(omega == 1, "omega", "method coil uses only the imitation reward: omega = 1")
    elif omega == 0:
        need(False, "omega", f"method {method} needs omega > 0 (omega = 0 is coadapt)")
    if method in ("cosil-no-update", "coil"):
        need(not v["update_demos"], "update_demos", f"method {method} keeps the initial demos")
    kinds = _robot_class(v["robot"]).marker_kinds
    need(
        len(v["markers"]) > 0 and set(v["markers"]) <= set(kinds),
        "markers",
        f"choose a non-empty subset of {kinds} for {v['robot']}",
    )


def _robot_class(robot: str) -> Any:
    from gymnasium.envs.registration import load_env_creator

    from cosil.envs import ROBOTS

    return load_env_creator(ROBOTS[robot].entry_point)
