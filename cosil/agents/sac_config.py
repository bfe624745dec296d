"""SAC's hyper-parameters (paper Table 2, Table 1's batch size), one typed field each.

:class:`SACConfig` is importable from :mod:`cosil.agents.sac` as before; it lives here to keep
the update module short.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from cosil.agents.normalizer import NormalizerConfig
from cosil.ranges import (
    AT_LEAST_0,
    AT_LEAST_1,
    FINITE,
    LAYERS,
    POSITIVE,
    UNIT,
    UNIT_OPEN_LOW,
    Range,
    check_fields,
)


@dataclass(frozen=True)
class SACConfig:
    """SAC hyper-parameters; defaults are the paper's Table 2 (and Table 1 batch size).

    Each field's meaning is its ``help`` metadata (the co-design command line shows it). The
    ``expert``/``bootstrap`` metadata say which fields the co-design's plain-SAC expert and
    bootstrap designs do not depend on (they never use the il stream); ``derived`` fields are
    set by the co-design config rather than by a flag of their own.
    """

    hidden_sizes: tuple[int, ...] = field(
        default=(256, 256),
        metadata={
            "help": "hidden layers of policy and critics (authors: 256 256 256)",
            "range": LAYERS,
        },
    )
    lr: float = field(
        default=3e-4,
        metadata={"help": "Adam learning rate of policy and critics", "range": POSITIVE},
    )
    gamma: float = field(
        default=0.99, metadata={"help": "discount", "range": Range(0, 1, high_open=True)}
    )
    tau: float = field(
        default=0.005,
        metadata={"help": "Polyak rate of the target critics", "range": UNIT_OPEN_LOW},
    )
    alpha: float = field(
        default=0.2,
        metadata={
            "help": "entropy weight, fixed unless auto_entropy (authors: 0.05)",
            "range": AT_LEAST_0,
        },
    )
    auto_entropy: bool = field(
        default=False, metadata={"help": "learn alpha towards target_entropy (paper: off)"}
    )
    target_entropy: float | None = field(
        default=None,
        metadata={
            "help": "entropy target of auto_entropy (none: -action dimension)",
            "range": Range(none="-action dimension", text="a finite number or none"),
        },
    )
    q_weight_decay: float = field(
        default=1e-5,
        metadata={"help": "critic L2 weight decay, added to the gradient", "range": AT_LEAST_0},
    )
    grad_clip_norm: float | None = field(
        default=None,
        metadata={
            "help": "global gradient-norm clip per network (none: off; authors: 10)",
            "range": Range(low=0, low_open=True, none="off"),
        },
    )
    batch_size: int = field(
        default=256, metadata={"help": "SAC batch size (Table 1)", "range": AT_LEAST_1}
    )
    omega: float = field(
        default=0.0,
        metadata={
            "help": "omega: weight of Q_IL in the policy loss, Eq. 13 (Appendix C)",
            "range": UNIT,
            "expert": False,
            "bootstrap": False,
        },
    )
    rl_reward_scale: float = field(
        default=1.0,
        metadata={
            "help": "env reward multiplier before normalising (authors: 0.05)",
            "range": POSITIVE,
        },
    )
    rl_norm: NormalizerConfig = field(
        default_factory=NormalizerConfig,
        metadata={"help": "normaliser of the env reward stream", "derived": True},
    )
    il_norm: NormalizerConfig = field(
        default_factory=NormalizerConfig,
        metadata={"help": "normaliser of the imitation reward stream", "derived": True},
    )
    prior_weight: float = field(
        default=1.0,
        metadata={
            "help": "weight of the policy-prior term (used only with the SAIL prior)",
            "range": AT_LEAST_0,
            "expert": False,
            "bootstrap": False,
        },
    )
    log_std_min: float = field(
        default=-20.0, metadata={"help": "lower clip of the policy log-std", "range": FINITE}
    )
    log_std_max: float = field(
        default=2.0, metadata={"help": "upper clip of the policy log-std", "range": FINITE}
    )

    def __post_init__(self) -> None:
        check_fields(self)
        object.__setattr__(self, "hidden_sizes", tuple(self.hidden_sizes))

    @classmethod
    def authors(cls, **overrides: Any) -> SACConfig:
        """The authors' code deviations from the paper (docs/authors-code.md).

        Three hidden layers, alpha 0.05, gradient clip 10, env reward scaled by 0.05, and both
        streams normalised as ``10 * (z + 1)`` with running statistics.
        """
        norm = NormalizerConfig(mode="running", scale=10.0, shift=1.0)
        kw: dict[str, Any] = dict(
            hidden_sizes=(256, 256, 256),
            alpha=0.05,
            grad_clip_norm=10.0,
            rl_reward_scale=0.05,
            rl_norm=norm,
            il_norm=norm,
        )
        kw.update(overrides)
        return cls(**kw)

    def with_omega(self, omega: float) -> SACConfig:
        return replace(self, omega=omega)
