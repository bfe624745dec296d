"""The configuration of one co-design run: every field typed, documented and validated.

Defaults are the paper's (Tables 1-3, Appendix C, F); the per-robot and per-method values come
from :mod:`cosil.coadapt.presets`. ``cosil train --help`` lists each field with its help text.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

METHODS = ("cosil", "cosil-no-update", "coadapt", "coil")
OPTIMISERS = ("pso", "random", "cmaes")
NORMALISATIONS = ("running", "batch")


def _f(default: Any, help: str, **kw: Any) -> Any:
    return field(default=default, metadata={"help": help, **kw})


@dataclass(frozen=True)
class CoDesignConfig:
    """One co-design run (Algorithm 1). See each field's help."""

    # --- what to run
    robot: str = _f("halfcheetah", "robot to co-design (halfcheetah, walker, humanoid, go1)")
    method: str = _f("cosil", f"co-design method: {', '.join(METHODS)}")
    seed: int = _f(0, "seed of every random number in the run")
    preset: str = _f("paper", "preset the defaults came from (paper, quick, smoke)")

    # --- schedule (Algorithm 1, Sec. 4.1)
    designs: int = _f(50, "designs chosen by the design optimiser after the bootstrap designs")
    bootstrap_designs: int = _f(5, "uniformly random designs trained with plain SAC first")
    episodes_per_design: int = _f(100, "E: training episodes on each design (Appendix C)")
    max_episode_steps: int = _f(1000, "steps per episode (Go1: 600)")
    random_steps: int = _f(1000, "uniformly random actions at the start of the first design")
    updates_per_step: int = _f(1, "individual-agent updates per environment step")
    update_every: int = _f(1, "env steps between update calls (that many updates run at once)")
    pop_updates: int = _f(
        0, "U_pop: population-agent updates per design (0: as many as the individual made)"
    )
    individual_p_fraction: float = _f(
        0.0,
        "fraction of each individual batch drawn from all designs P instead of the current "
        "design C (paper: 0; the Co-Adaptation code: 0.1)",
    )

    # --- self-imitation (Sec. 3.3-3.6, Table 3)
    omega: float = _f(0.1, "omega: weight of Q_IL in the policy loss, Eq. 13 (Appendix C)")
    omega_opt: float = _f(0.1, "omega_opt: weight of Q_IL in the design objective, Eq. 14")
    markers: tuple[str, ...] = _f(("foot",), "marker sets of the features phi(s)")
    demos: int = _f(10, "demonstration episodes kept in D (10/20/40, Table 1)")
    update_demos: bool = _f(True, "re-select demonstrations from own episodes (Sec. 3.6)")
    demo_update_every: int = _f(20, "episodes between demonstration updates within a design")
    demo_update_fraction: float = _f(0.3, "fraction of D that may be replaced at each update")
    demo_candidates: int = _f(10, "recent episodes that may replace demonstrations")
    expert_episodes: int = _f(200, "SAC episodes of the expert whose episodes seed D")
    sail_pretrain_updates: int = _f(10_000, "SAIL critic updates after each design change")
    sail_batch_size: int = _f(64, "SAIL critic batch size (Table 3)")
    sail_hidden: tuple[int, ...] = _f((256, 256), "SAIL critic hidden layers (Table 3: 256)")
    sail_lr: float = _f(3e-4, "SAIL critic learning rate")
    sail_weight_decay: float = _f(1e-5, "SAIL critic weight decay")
    gradient_penalty: float = _f(10.0, "WGAN-GP lambda of the SAIL critic")
    sail_prior: bool = _f(False, "add the authors' inverse-dynamics policy prior")

    # --- SAC (Table 2)
    hidden: tuple[int, ...] = _f((256, 256), "hidden layers of policy and critics")
    lr: float = _f(3e-4, "learning rate of policy and critics")
    gamma: float = _f(0.99, "discount")
    tau: float = _f(0.005, "target-network Polyak rate")
    alpha: float = _f(0.2, "entropy weight (fixed unless auto_entropy)")
    auto_entropy: bool = _f(False, "tune alpha automatically (paper: off)")
    q_weight_decay: float = _f(1e-5, "critic weight decay")
    grad_clip: float = _f(0.0, "global gradient-norm clip (0: off; authors: 10)")
    batch_size: int = _f(256, "SAC batch size (Table 1)")
    buffer_capacity: int = _f(2_000_000, "capacity of the all-designs buffer P (Table 1)")
    normalisation: str = _f("running", f"reward z-score statistics: {', '.join(NORMALISATIONS)}")
    rl_reward_scale: float = _f(1.0, "env reward multiplier before normalising (authors: 0.05)")
    reward_norm_scale: float = _f(
        1.0, "both streams' reward is scale * (z + shift) (paper: plain z-score; authors: 10)"
    )
    reward_norm_shift: float = _f(0.0, "shift inside the normalised reward (authors: 1)")

    # --- design optimisation (Sec. 3.5, Eq. 14)
    optimiser: str = _f("pso", f"design optimiser: {', '.join(OPTIMISERS)}")
    pso_particles: int = _f(700, "PSO particles")
    pso_iterations: int = _f(250, "PSO iterations (also CMA-ES iterations)")
    pso_c1: float = _f(0.5, "PSO cognitive coefficient")
    pso_c2: float = _f(0.3, "PSO social coefficient")
    pso_w: float = _f(0.9, "PSO inertia")
    random_samples: int = _f(10_000, "designs evaluated by the random-search optimiser")
    start_states: int = _f(32, "start states s0 ~ R0 averaged in Eq. 14")
    alternate_random: bool = _f(
        False, "every other design uniformly random (the Co-Adaptation code's exploration)"
    )

    # --- bookkeeping
    score_top_fraction: float = _f(0.2, "a design's score: mean of its best fraction of episodes")
    checkpoint_minutes: float = _f(10.0, "minutes between checkpoints within a design")
    cache_dir: str = _f(
        "", "where experts and bootstrap designs are cached (default ~/.cache/cosil)"
    )
    share_bootstrap: bool = _f(
        True,
        "reuse the cached bootstrap designs of runs with the same robot, seed and settings "
        "(identical results: the bootstrap is plain SAC for every method)",
    )

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def uses_imitation(self) -> bool:
        """Whether any imitation part (expert, demos, SAIL, Q_IL) is built."""
        return self.omega > 0 or self.omega_opt > 0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> CoDesignConfig:
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ValueError(f"unknown config fields {unknown}; allowed: {sorted(names)}")
        cast = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
        return cls(**cast)


def _validate(c: CoDesignConfig) -> None:
    from cosil.envs import ROBOTS

    def need(ok: bool, name: str, allowed: str) -> None:
        if not ok:
            raise ValueError(f"{name} = {getattr(c, name)!r} is not allowed; {allowed}")

    need(c.robot in ROBOTS, "robot", f"choose one of {sorted(ROBOTS)}")
    need(c.method in METHODS, "method", f"choose one of {list(METHODS)}")
    need(c.optimiser in OPTIMISERS, "optimiser", f"choose one of {list(OPTIMISERS)}")
    need(c.normalisation in NORMALISATIONS, "normalisation", f"choose one of {NORMALISATIONS}")
    for name in (
        "designs",
        "bootstrap_designs",
        "random_steps",
        "pop_updates",
        "expert_episodes",
        "sail_pretrain_updates",
        "seed",
    ):
        need(getattr(c, name) >= 0, name, "it must be >= 0")
    for name in (
        "episodes_per_design",
        "max_episode_steps",
        "updates_per_step",
        "update_every",
        "demos",
        "demo_update_every",
        "demo_candidates",
        "sail_batch_size",
        "batch_size",
        "pso_particles",
        "pso_iterations",
        "random_samples",
        "start_states",
    ):
        need(getattr(c, name) >= 1, name, "it must be >= 1")
    for name in ("omega", "omega_opt", "demo_update_fraction", "individual_p_fraction"):
        need(0.0 <= getattr(c, name) <= 1.0, name, "it must be in [0, 1]")
    need(0.0 < c.score_top_fraction <= 1.0, "score_top_fraction", "it must be in (0, 1]")
    for name in ("lr", "sail_lr", "tau", "checkpoint_minutes"):
        need(getattr(c, name) > 0, name, "it must be > 0")
    need(0.0 <= c.gamma < 1.0, "gamma", "it must be in [0, 1)")
    for name in ("alpha", "q_weight_decay", "grad_clip", "sail_weight_decay", "gradient_penalty"):
        need(getattr(c, name) >= 0, name, "it must be >= 0")
    need(c.rl_reward_scale > 0, "rl_reward_scale", "it must be > 0")
    need(c.reward_norm_scale > 0, "reward_norm_scale", "it must be > 0")
    need(math.isfinite(c.reward_norm_shift), "reward_norm_shift", "it must be a finite number")
    for name in ("hidden", "sail_hidden"):
        sizes = getattr(c, name)
        need(len(sizes) > 0 and all(int(h) >= 1 for h in sizes), name, "positive layer sizes")
    need(c.buffer_capacity >= c.batch_size, "buffer_capacity", "it must be >= batch_size")
    if c.method == "coadapt":
        need(c.omega == 0 and c.omega_opt == 0, "omega", "method coadapt uses omega = 0")
    elif c.method == "coil":
        need(c.omega == 1, "omega", "method coil uses only the imitation reward: omega = 1")
    elif c.omega == 0:
        need(False, "omega", f"method {c.method} needs omega > 0 (omega = 0 is coadapt)")
    if c.method in ("cosil-no-update", "coil"):
        need(not c.update_demos, "update_demos", f"method {c.method} keeps the initial demos")
    kinds = _robot_class(c.robot).marker_kinds
    need(
        len(c.markers) > 0 and set(c.markers) <= set(kinds),
        "markers",
        f"choose a non-empty subset of {kinds} for {c.robot}",
    )


def _robot_class(robot: str) -> Any:
    from gymnasium.envs.registration import load_env_creator

    from cosil.envs import ROBOTS

    return load_env_creator(ROBOTS[robot].entry_point)
