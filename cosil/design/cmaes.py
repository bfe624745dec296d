"""CMA-ES design optimiser through the ``cma`` package (ask/tell), one batched call per generation.

The search runs in the unit cube: designs are ``lower + u * (upper - lower)`` with ``u`` in
``[0, 1]^d``, so one step size ``sigma0`` means the same fraction of the box in every dimension
(design parameters of different limbs differ several-fold in scale). Bounds are enforced by
``cma``'s ``BoundTransform``, so every asked solution is already feasible; a final clip only
guards round-off.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
from jax.tree_util import Partial

from cosil.agents.transfer import to_device
from cosil.design import rng
from cosil.design.base import (
    Objective,
    OptimiserResult,
    as_partial,
    evaluate,
    validate_bounds,
)
from cosil.ranges import AT_LEAST_1, UNIT_OPEN_LOW, Range, check_fields

X0_MODES = ("center", "random")


@dataclass(frozen=True)
class CMAESConfig:
    """CMA-ES settings; each field's meaning is its ``help`` metadata. The run may stop before
    ``iterations`` on ``cma``'s own convergence tests (tolx, tolfun, ...): check
    ``evaluations``."""

    population: int | None = field(
        default=16,
        metadata={
            "help": "CMA-ES solutions per generation (none: cma's 4 + 3 ln d; >= 2)",
            "range": Range(low=2, none="cma's default"),
        },
    )
    iterations: int = field(
        default=100, metadata={"help": "CMA-ES maximum generations", "range": AT_LEAST_1}
    )
    sigma0: float = field(
        default=0.3,
        metadata={
            "help": "CMA-ES initial step size, a fraction of the box, (0, 1]",
            "range": UNIT_OPEN_LOW,
        },
    )
    x0: Literal["center", "random"] = field(
        default="random",
        metadata={"help": "CMA-ES start: the box centre or a uniform random design"},
    )

    def __post_init__(self) -> None:
        check_fields(self)
        if self.x0 not in X0_MODES:
            raise ValueError(f"x0 must be one of {X0_MODES}, got {self.x0!r}")


@jax.jit
def _score(f: Partial, lo: jax.Array, hi: jax.Array, u: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Map unit-cube solutions to designs and evaluate the whole generation in one call."""
    designs = jnp.clip(lo + u * (hi - lo), lo, hi)
    return designs, evaluate(f, designs)


@dataclass(frozen=True)
class CMAES:
    """CMA-ES optimiser (maximises; ``cma`` minimises the negated objective)."""

    config: CMAESConfig = CMAESConfig()
    name: str = "cmaes"

    def optimise(
        self,
        objective: Objective,
        lower: jax.Array | np.ndarray,
        upper: jax.Array | np.ndarray,
        key: jax.Array,
    ) -> OptimiserResult:
        """Run ask/tell generations; same key gives the identical result."""
        lo, hi = validate_bounds(lower, upper)
        fn = as_partial(objective)
        t0 = time.perf_counter()
        d = lo.shape[0]
        span = hi - lo
        gen = rng.numpy_generator(key)
        # cma seeds numpy's global RNG from this; 0 would mean "seed from the clock".
        seed = int(gen.integers(1, 2**31 - 1))
        u0 = np.full(d, 0.5) if self.config.x0 == "center" else gen.uniform(size=d)
        opts: dict[str, object] = {"bounds": [0.0, 1.0], "seed": seed, "verbose": -9}
        if self.config.population is not None:
            opts["popsize"] = self.config.population
        import cma  # here, not at the top: it imports SciPy's statistics (1.5 s a process)

        es = cma.CMAEvolutionStrategy(u0, self.config.sigma0, opts)

        lo_j, hi_j = to_device(lo), to_device(hi)
        best_design, best_value = lo + u0.astype(np.float32) * span, -np.inf
        history: list[float] = []
        evaluations = 0
        for _ in range(self.config.iterations):
            if es.stop():
                break
            solutions = es.ask()
            u = jnp.asarray(np.stack(solutions), dtype=jnp.float32)
            designs, values = jax.device_get(_score(fn, lo_j, hi_j, u))
            values = np.asarray(values, dtype=np.float64)
            evaluations += len(solutions)
            i = int(np.argmax(values))
            if values[i] > best_value:
                best_value, best_design = float(values[i]), np.asarray(designs[i])
            # cma cannot rank infinite costs: put them just outside the finite range.
            cost = -values
            finite = np.isfinite(cost)
            top, bottom = (cost[finite].max(), cost[finite].min()) if finite.any() else (0.0, 0.0)
            cost = np.where(cost == np.inf, top + 1.0, cost)
            cost = np.where(cost == -np.inf, bottom - 1.0, cost)
            es.tell(solutions, cost.tolist())
            history.append(best_value)
        return OptimiserResult(
            best_design=np.asarray(best_design, dtype=np.float32),
            best_value=float(best_value),
            evaluations=evaluations,
            history=np.asarray(history, dtype=np.float32),
            wall_s=time.perf_counter() - t0,
        )
