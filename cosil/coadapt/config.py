"""The configuration of one co-design run: one config per component, nested, every leaf typed,
documented and validated.

Defaults are the paper's (Tables 1-3, Appendix C, F); the per-robot and per-method values come
from :mod:`cosil.coadapt.presets`. Python reads the nested configs (``config.sac.lr``,
``config.design.pso.n_particles``); the command line, presets, overrides and ``config.json`` use
each leaf's one flat name (``lr``, ``pso_particles``), derived from the declarations by
:mod:`cosil.coadapt.fields`. ``cosil train --help`` lists each with its help text.

Each leaf declares (metadata ``expert``, ``bootstrap``) whether the cached expert and the shared
bootstrap designs depend on it; their cache keys are derived from that (:mod:`cosil.runs.cache`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from cosil.agents import NormalizerConfig, SACConfig
from cosil.coadapt import fields
from cosil.coadapt.validate import METHODS, validate
from cosil.design import CMAESConfig, PSOConfig, RandomSearchConfig
from cosil.design.registry import OPTIMISERS
from cosil.envs.base import PAPER_DESIGN_BOUNDS
from cosil.imitation import SailConfig
from cosil.ranges import AT_LEAST_0, AT_LEAST_1, POSITIVE, UNIT, UNIT_OPEN_LOW, Range

#: A seed is a 32-bit unsigned integer (numpy's and JAX's seeds).
SEEDS = Range(0, 2**32, high_open=True, text="it must be in [0, 2**32)")
#: What a config.json written before a field existed ran with, where that is not the field's
#: default: ``surrogate_states`` came in cosil 0.6, and before it Eq. 14 ran over swapped states.
BEFORE_FIELD: dict[str, Any] = {"surrogate_states": "swapped"}


def _f(
    default: Any,
    help: str,
    *,
    expert: bool,
    bootstrap: bool,
    range: Range | None = None,
    choices: tuple[Any, ...] | None = None,
) -> Any:
    """A leaf: its help, whether the expert and the bootstrap designs depend on it, and its
    allowed values (a numeric leaf's ``range``; ``choices``)."""
    meta: dict[str, Any] = {"help": help, "expert": expert, "bootstrap": bootstrap}
    meta |= {"range": range} if range is not None else {}
    meta |= {"choices": choices} if choices is not None else {}
    return field(default=default, metadata=meta)


def _group(factory: Callable[[], Any], prefix: str | None = None, **deps: bool) -> Any:
    """A nested config; ``deps`` (expert, bootstrap) apply to leaves that declare none."""
    meta: dict[str, Any] = dict(deps)
    if prefix is not None:
        meta["prefix"] = prefix
    return field(default_factory=factory, metadata=meta)


@dataclass(frozen=True)
class ScheduleConfig:
    """How long the run is and how often the agents learn (Algorithm 1, Sec. 4.1)."""

    designs: int = _f(
        50, "designs chosen by the design optimiser after the bootstrap designs",
        expert=False, bootstrap=False, range=AT_LEAST_0,
    )  # fmt: skip
    bootstrap_designs: int = _f(
        5,
        "uniformly random designs trained with plain SAC first",
        expert=False,
        bootstrap=True,
        range=AT_LEAST_0,
    )
    episodes_per_design: int = _f(
        100,
        "E: training episodes on each design (Appendix C)",
        expert=False,
        bootstrap=True,
        range=AT_LEAST_1,
    )
    max_episode_steps: int = _f(
        1000, "steps per episode (Go1: 600)", expert=True, bootstrap=True, range=AT_LEAST_1
    )
    random_steps: int = _f(
        1000, "uniformly random actions at the start of the first design",
        expert=True, bootstrap=True, range=AT_LEAST_0,
    )  # fmt: skip
    updates_per_step: int = _f(
        1,
        "individual-agent updates per environment step",
        expert=True,
        bootstrap=True,
        range=AT_LEAST_1,
    )
    update_every: int = _f(
        1, "env steps between update calls (that many updates run at once)",
        expert=True, bootstrap=True, range=AT_LEAST_1,
    )  # fmt: skip
    pop_updates: int = _f(
        0, "U_pop: population-agent updates per design (0: as many as the individual made)",
        expert=False, bootstrap=True, range=AT_LEAST_0,
    )  # fmt: skip
    individual_p_fraction: float = _f(
        0.0,
        "fraction of each individual batch drawn from all designs P instead of the current "
        "design C (paper: 0; the Co-Adaptation code: 0.1)",
        expert=False, bootstrap=True, range=UNIT,
    )  # fmt: skip
    buffer_capacity: int = _f(
        2_000_000,
        "capacity of the all-designs buffer P (Table 1)",
        expert=False,
        bootstrap=True,
        range=AT_LEAST_1,
    )


@dataclass(frozen=True)
class ImitationConfig:
    """The features, the expert and the demonstrations D (Sec. 3.3, 3.6, 4.1, Table 1)."""

    markers: tuple[str, ...] = _f(
        ("foot",), "marker sets of the features phi(s)", expert=True, bootstrap=True
    )
    demos: int = _f(
        10,
        "demonstration episodes kept in D (10/20/40, Table 1)",
        expert=True,
        bootstrap=False,
        range=AT_LEAST_1,
    )
    update_demos: bool = _f(
        True, "re-select demonstrations from own episodes (Sec. 3.6)", expert=False,
        bootstrap=False,
    )  # fmt: skip
    demo_update_every: int = _f(
        20, "episodes between demonstration updates within a design (0: only at design changes)",
        expert=False, bootstrap=False, range=AT_LEAST_0,
    )  # fmt: skip
    demo_update_fraction: float = _f(
        0.3,
        "fraction of D that may be replaced at each update",
        expert=False,
        bootstrap=False,
        range=UNIT,
    )
    demo_candidates: int = _f(
        10,
        "recent episodes that may replace demonstrations",
        expert=False,
        bootstrap=False,
        range=AT_LEAST_1,
    )
    expert_episodes: int = _f(
        200,
        "SAC episodes of the expert whose episodes seed D",
        expert=True,
        bootstrap=False,
        range=AT_LEAST_0,
    )
    reset_il_norm: bool = _f(
        False,
        "reset the running r_IL statistics (Sec. 3.4) whenever the SAIL critic is pre-trained "
        "anew after a design change (the authors' code never resets them)",
        expert=False, bootstrap=False,
    )  # fmt: skip


@dataclass(frozen=True)
class DesignConfig:
    """Line 21: the next design maximises Eq. (14) (Sec. 3.5) with the chosen optimiser."""

    optimiser: str = _f(
        "pso", "design optimiser", expert=False, bootstrap=False, choices=tuple(OPTIMISERS)
    )
    omega_opt: float = _f(
        0.1, "omega_opt: weight of Q_IL in the design objective, Eq. 14",
        expert=False, bootstrap=False, range=UNIT,
    )  # fmt: skip
    bounds: tuple[float, float] = field(
        default=PAPER_DESIGN_BOUNDS,
        metadata={
            "name": "design_bounds",
            "help": "the design box as multiples of the stock design, LOW HIGH with "
            "0 < LOW < 1 <= HIGH: the paper's 0.2 2.0 (Appendix C); the authors' code 0.5 2.0",
            "expert": True,  # the expert trains on a design drawn from the box
            "bootstrap": True,
            "range": Range(
                0, low_open=True, items=True, length=2, text="it must be two numbers > 0"
            ),
        },
    )
    start_states: int = _f(
        32,
        "start states s0 ~ R0 averaged in Eq. 14",
        expert=False,
        bootstrap=False,
        range=AT_LEAST_1,
    )
    surrogate_states: str = _f(
        "candidate",
        "the start states Eq. 14 averages over: 'candidate' (each candidate's own start "
        "states, s0 ~ p(s0 | xi): R0's recorded reset noise at that design's start), "
        "'swapped' (R0 as recorded under other designs, only the design entries replaced: "
        "cosil 0.5) or 'replay' (random states from P with the design replaced, as many as "
        "start_states: the authors' CoSIL code)",
        expert=False,
        bootstrap=False,
        choices=("candidate", "swapped", "replay"),
    )
    alternate_random: bool = _f(
        False, "every other design uniformly random (the Co-Adaptation code's exploration)",
        expert=False, bootstrap=False,
    )  # fmt: skip
    sequence: tuple[tuple[float, ...], ...] = field(
        default=(),
        metadata={
            "name": "design_sequence",
            "help": "designs replayed in order after the bootstrap instead of chosen (a "
            "controlled comparison of learning on given designs; cosil train "
            "--design-sequence FILE reads them from another run's designs.jsonl); empty: "
            "choose each design with the optimiser",
            "expert": False,
            "bootstrap": False,
        },
    )
    pso: PSOConfig = _group(PSOConfig, expert=False, bootstrap=False)
    #: CMA-ES runs as many generations as PSO iterations unless told otherwise.
    cmaes: CMAESConfig = _group(lambda: CMAESConfig(iterations=250), expert=False, bootstrap=False)
    random: RandomSearchConfig = _group(RandomSearchConfig, expert=False, bootstrap=False)

    @property
    def chosen(self) -> PSOConfig | RandomSearchConfig | CMAESConfig:
        """The settings of the chosen optimiser: each optimiser's group is named as the
        optimiser is registered (``cosil.design.registry.OPTIMISERS``; a test checks it)."""
        return getattr(self, self.optimiser)


@dataclass(frozen=True)
class BookkeepingConfig:
    """How designs are scored and where checkpoints and caches go."""

    score_top_fraction: float = _f(
        0.2, "a design's score: mean of its best fraction of episodes",
        expert=False, bootstrap=True, range=UNIT_OPEN_LOW,
    )  # fmt: skip
    checkpoint_minutes: float = _f(
        10.0,
        "minutes between checkpoints within a design",
        expert=False,
        bootstrap=False,
        range=POSITIVE,
    )
    cache_dir: str = _f(
        "", "where experts and bootstrap designs are cached (default ~/.cache/cosil); a path "
        "of this machine, so train --config never takes it from the file",
        expert=False, bootstrap=False,
    )  # fmt: skip
    share_bootstrap: bool = _f(
        True,
        "reuse the cached bootstrap designs of runs with the same robot, seed and settings "
        "(identical results: the bootstrap is plain SAC for every method)",
        expert=False, bootstrap=False,
    )  # fmt: skip


@dataclass(frozen=True)
class CoDesignConfig:
    """One co-design run (Algorithm 1). See each field's help.

    ``sac.rl_norm`` and ``sac.il_norm`` are both ``reward_norm``: the streams are normalised
    alike (Sec. 3.4)."""

    robot: str = _f(
        "halfcheetah", "robot to co-design: halfcheetah, walker, humanoid, go1 or one registered",
        expert=True, bootstrap=True,
    )  # fmt: skip
    method: str = _f(
        "cosil", f"co-design method: {', '.join(METHODS)}", expert=False, bootstrap=False
    )
    seed: int = _f(
        0, "seed of every random number in the run", expert=True, bootstrap=True, range=SEEDS
    )
    preset: str = _f(
        "paper", "preset the defaults came from (paper, quick, smoke)",
        expert=False, bootstrap=False,
    )  # fmt: skip
    reward_scale: Literal["paper", "authors"] = _f(
        "paper",
        "reward scale preset the defaults came from: paper (z-score, alpha 0.2) or authors "
        "(10 (z + 1), alpha 0.05); the fields it sets (alpha, reward_norm_*) are what count",
        expert=False, bootstrap=False,
    )  # fmt: skip
    schedule: ScheduleConfig = _group(ScheduleConfig, prefix="")
    imitation: ImitationConfig = _group(ImitationConfig, prefix="")
    sac: SACConfig = _group(lambda: SACConfig(omega=0.1), prefix="", expert=True, bootstrap=True)
    reward_norm: NormalizerConfig = _group(NormalizerConfig, expert=True, bootstrap=True)
    sail: SailConfig = _group(SailConfig, expert=False, bootstrap=False)
    design: DesignConfig = _group(DesignConfig, prefix="")
    bookkeeping: BookkeepingConfig = _group(BookkeepingConfig, prefix="")

    def __post_init__(self) -> None:
        norms = {"rl_norm": self.reward_norm, "il_norm": self.reward_norm}
        object.__setattr__(self, "sac", dataclasses.replace(self.sac, **norms))
        validate(self.to_dict(), fields.leaves(type(self)))

    @property
    def uses_imitation(self) -> bool:
        """Whether any imitation part (expert, demos, SAIL, Q_IL) is built."""
        return self.sac.omega > 0 or self.design.omega_opt > 0

    def to_dict(self) -> dict[str, Any]:
        """The flat ``{name: value}`` of every leaf (``config.json``)."""
        return fields.flatten(self)

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """Every flat field at its default."""
        return {leaf.name: leaf.default for leaf in fields.leaves(cls)}

    @classmethod
    def as_ran(cls, values: dict[str, Any]) -> dict[str, Any]:
        """A ``config.json``'s flat ``values`` completed as its run ran: a field it lacks (an
        older cosil wrote it) at its value before the field existed (:data:`BEFORE_FIELD`),
        else at its default. Nothing is checked."""
        return cls.defaults() | BEFORE_FIELD | values

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> CoDesignConfig:
        """The config with the flat-named ``values`` set, the rest at their defaults; raises
        ``ValueError`` naming an unknown or invalid field, its value and what is allowed."""
        values = fields.cast(cls, values)
        # Checked flat before the components are built, so errors name the flat field.
        validate(cls.defaults() | values, fields.leaves(cls))
        return fields.unflatten(cls, values)

    def replace(self, **values: Any) -> CoDesignConfig:
        """A copy with the flat-named fields in ``values`` changed."""
        return self.from_dict(self.to_dict() | values)
