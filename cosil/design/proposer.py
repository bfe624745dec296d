"""Choosing the next design: optimised, or (Co-Adaptation's option) alternately uniform random."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import jax
import numpy as np

from cosil.design import rng
from cosil.design.base import Objective, Optimiser, OptimiserResult, validate_bounds


@dataclass(frozen=True)
class DesignProposal:
    """The next design and where it came from.

    Attributes:
        design: the design, shape ``(d,)``, inside the bounds.
        source: ``"optimised"`` or ``"random"``.
        result: the optimiser's result for an optimised design, ``None`` for a random one.
    """

    design: np.ndarray
    source: Literal["optimised", "random"]
    result: OptimiserResult | None


def uses_random_design(iteration_index: int, alternate_random: bool) -> bool:
    """Whether design iteration ``iteration_index`` (0-based, after the bootstrap) is random.

    Co-Adaptation (Luck et al., 2019) optimises the first design after its initial designs and
    then alternates, so with 0-based indices the even iterations are optimised and the odd ones
    uniformly random. The CoSIL code always optimises (``alternate_random=False``).
    """
    if isinstance(iteration_index, bool) or not isinstance(iteration_index, int | np.integer):
        raise ValueError(f"iteration_index must be an integer >= 0, got {iteration_index!r}")
    if iteration_index < 0:
        raise ValueError(f"iteration_index must be an integer >= 0, got {iteration_index!r}")
    return bool(alternate_random) and iteration_index % 2 == 1


def propose_design(
    iteration_index: int,
    optimiser: Optimiser,
    objective: Objective,
    bounds: tuple[np.ndarray | jax.Array, np.ndarray | jax.Array],
    key: jax.Array,
    alternate_random: bool = False,
) -> DesignProposal:
    """Return the design for design iteration ``iteration_index``.

    A random iteration (see :func:`uses_random_design`) draws a uniform design from ``key``
    without evaluating the objective; otherwise the optimiser maximises ``objective``.
    """
    lower, upper = validate_bounds(*bounds)
    if uses_random_design(iteration_index, alternate_random):
        u = rng.numpy_generator(key).uniform(size=lower.shape).astype(np.float32)
        design = np.clip(lower + u * (upper - lower), lower, upper).astype(np.float32)
        return DesignProposal(design=design, source="random", result=None)
    result = optimiser.optimise(objective, lower, upper, key)
    return DesignProposal(design=result.best_design, source="optimised", result=result)
