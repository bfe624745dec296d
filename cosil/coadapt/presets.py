"""Presets: the paper's per-robot settings, the four methods, and run sizes.

A config is built in layers, later ones winning: the paper's defaults for the robot (Appendix C,
F), the method, the size preset (``paper``, ``quick`` or ``smoke``), the reward-scale preset
(``paper`` or ``authors``), then the user's overrides. :func:`rebase` moves a finished config
onto other layers, keeping its customisations.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from cosil.coadapt.config import METHODS, CoDesignConfig

#: Appendix C and F. Go1's omega and demonstration count are not given: Walker's are used.
ROBOT_PRESETS: dict[str, dict[str, Any]] = {
    "halfcheetah": {"episodes_per_design": 100, "omega": 0.1, "omega_opt": 0.1, "demos": 10},
    "walker": {"episodes_per_design": 200, "omega": 0.2, "omega_opt": 0.2, "demos": 20},
    "humanoid": {
        "episodes_per_design": 300,
        "omega": 0.2,
        "omega_opt": 0.2,
        "demos": 40,
        "markers": ("foot", "hand"),
    },
    "go1": {
        "episodes_per_design": 500,
        "max_episode_steps": 600,
        "omega": 0.2,
        "omega_opt": 0.2,
        "demos": 20,
    },
}

#: Sec. 4.4: what distinguishes the methods. CoSIL keeps the robot's omega.
METHOD_PRESETS: dict[str, dict[str, Any]] = {
    "cosil": {"update_demos": True},
    "cosil-no-update": {"update_demos": False},
    "coadapt": {"omega": 0.0, "omega_opt": 0.0, "update_demos": False},
    "coil": {"omega": 1.0, "omega_opt": 1.0, "update_demos": False},
}

#: Run sizes. ``quick`` co-designs a robot in about a quarter of an hour on 2 CPU cores;
#: ``smoke`` exercises every step of Algorithm 1 in well under a minute (for tests).
SIZE_PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "quick": {
        "designs": 3,
        "bootstrap_designs": 2,
        "episodes_per_design": 5,
        "expert_episodes": 30,  # HalfCheetah: training return ~3700, demonstrations ~4000+
        "demo_update_every": 3,
        "demo_candidates": 3,
        "sail_pretrain_updates": 1000,
        "pop_updates": 2000,
        "pso_particles": 200,
        "pso_iterations": 50,
        "cmaes_iterations": 50,
        "buffer_capacity": 200_000,
    },
    "smoke": {
        "designs": 2,
        "bootstrap_designs": 1,
        "episodes_per_design": 3,
        "max_episode_steps": 25,
        "random_steps": 25,
        "expert_episodes": 2,
        "demos": 4,
        "demo_update_every": 2,
        "demo_candidates": 2,
        "sail_pretrain_updates": 10,
        "pop_updates": 20,
        "hidden_sizes": (32, 32),
        "sail_hidden_sizes": (32, 32),
        "batch_size": 16,
        "sail_batch_size": 8,
        "buffer_capacity": 5_000,
        "pso_particles": 16,
        "pso_iterations": 4,
        "cmaes_iterations": 4,
        "random_samples": 64,
        "start_states": 4,
    },
}

#: The reward scale against the entropy bonus (measured in docs/results/reward-scale/): the
#: paper's plain z-score with alpha 0.2 (Sec. 3.4, Table 3), or the authors' code, ``10 (z + 1)``
#: with alpha 0.05, which weighs the reward about 40 x more against the entropy and rewards
#: survival (z + 1 > 0).
REWARD_SCALE_PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"alpha": 0.2, "reward_norm_scale": 1.0, "reward_norm_shift": 0.0},
    "authors": {"alpha": 0.05, "reward_norm_scale": 10.0, "reward_norm_shift": 1.0},
}

DEFAULT_REWARD_SCALE = "paper"

#: Per-robot adjustments of a size preset (long episodes shortened where the size demands).
SIZE_ROBOT_PRESETS: dict[tuple[str, str], dict[str, Any]] = {
    ("quick", "humanoid"): {"max_episode_steps": 300},
    ("quick", "go1"): {"max_episode_steps": 300},
}


def robot_preset(robot: str) -> dict[str, Any]:
    """The first layer of a robot's config: its registered episode length and defaults, and
    (the paper's four) Appendix C and F. A robot of the user's whose marker kinds leave out
    "foot" (the default marker) marks all of its kinds."""
    from cosil.envs import ROBOTS, unknown_robot

    if robot not in ROBOTS:
        raise ValueError(unknown_robot(robot))
    entry = ROBOTS[robot]
    values: dict[str, Any] = {"max_episode_steps": entry.max_episode_steps}
    if robot not in ROBOT_PRESETS:
        kinds = gym.envs.registration.load_env_creator(entry.entry_point).marker_kinds
        if "foot" not in kinds:
            values["markers"] = tuple(kinds)
    return values | dict(entry.config) | ROBOT_PRESETS.get(robot, {})


def make_config(
    robot: str,
    method: str = "cosil",
    preset: str = "paper",
    seed: int = 0,
    **overrides: Any,
) -> CoDesignConfig:
    """The config of ``robot`` x ``method`` x ``preset``, with ``overrides`` applied last;
    ``overrides["reward_scale"]`` picks the reward-scale preset, whose fields any other
    override still overrides.

    ``omega_opt`` follows an overridden ``omega`` unless it is given too, so that Eq. 13 and
    Eq. 14 weigh the imitation stream alike (the paper uses one omega for both)."""
    base = robot_preset(robot)
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not allowed; choose one of {list(METHODS)}")
    if preset not in SIZE_PRESETS:
        raise ValueError(f"preset = {preset!r} is not allowed; choose one of {list(SIZE_PRESETS)}")
    values: dict[str, Any] = {"robot": robot, "method": method, "preset": preset, "seed": seed}
    values |= base
    values |= METHOD_PRESETS[method]
    values |= SIZE_PRESETS[preset]
    values |= SIZE_ROBOT_PRESETS.get((preset, robot), {})
    scale = overrides.get("reward_scale", DEFAULT_REWARD_SCALE)
    if scale not in REWARD_SCALE_PRESETS:
        raise ValueError(
            f"reward_scale = {scale!r} is not allowed; choose one of {list(REWARD_SCALE_PRESETS)}"
        )
    values |= {"reward_scale": scale} | REWARD_SCALE_PRESETS[scale]
    values |= overrides
    if "omega" in overrides and "omega_opt" not in overrides:
        values["omega_opt"] = overrides["omega"]
    return CoDesignConfig.from_dict(values)


#: The preset layers a config records: its robot, method, size preset and reward scale.
LAYERS = ("robot", "method", "preset", "reward_scale")


def rebase(values: dict[str, Any], **layers: str) -> dict[str, Any]:
    """``values`` (every flat field of a config, as ``to_dict`` gives them) moved onto other
    preset ``layers`` (names of :data:`LAYERS`; those not given stay as ``values`` has them).

    Each field on which the presets of the old and of the new layers differ takes the new
    preset's value (what the changed layer implies); every other field keeps its value in
    ``values`` (a customisation survives). So ``make_config(A, **custom).to_dict()`` rebased onto
    ``B`` is ``make_config(B, **custom).to_dict()`` where the presets of A and B agree on the
    ``custom`` fields."""
    unknown = sorted(set(layers) - set(LAYERS))
    if unknown:
        raise ValueError(f"rebase: {unknown} are no preset layers; choose among {list(LAYERS)}")
    old = {name: values[name] for name in LAYERS}
    new = old | layers
    if new == old:
        return dict(values)
    before, after = preset_values(**old), preset_values(**new)
    return {name: after[name] if before[name] != after[name] else v for name, v in values.items()}


def preset_values(robot: str, method: str, preset: str, reward_scale: str) -> dict[str, Any]:
    """The flat fields of the presets alone (no overrides) for these layers."""
    return make_config(robot, method, preset, reward_scale=reward_scale).to_dict()


def bootstrap_config(config: CoDesignConfig) -> CoDesignConfig:
    """The plain-SAC run of ``config``'s bootstrap designs alone (Sec. 4.1): the same for every
    method, so runs with the same robot, seed and settings can share it."""
    return config.replace(
        method="coadapt",
        omega=0.0,
        omega_opt=0.0,
        update_demos=False,
        designs=0,
        share_bootstrap=False,
    )
