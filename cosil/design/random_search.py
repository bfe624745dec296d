"""Uniform random search over the design box: the baseline optimiser and a sanity check for PSO."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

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
from cosil.ranges import AT_LEAST_1, check_fields


@dataclass(frozen=True)
class RandomSearchConfig:
    """Random search settings; each field's meaning is its ``help`` metadata. Chunks run
    sequentially inside one jitted ``lax.map``, so memory stays at one chunk's activations."""

    n_samples: int = field(
        default=10_000,
        metadata={
            "help": "designs evaluated by random search",
            "name": "samples",
            "range": AT_LEAST_1,
        },
    )
    chunk: int = field(
        default=1024,
        metadata={"help": "random-search designs per objective call", "range": AT_LEAST_1},
    )

    def __post_init__(self) -> None:
        check_fields(self)


def _random_run(
    objective: Partial,
    lower: jax.Array,
    upper: jax.Array,
    key: jax.Array,
    config: RandomSearchConfig,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Sample, evaluate chunk by chunk, and return (best design, best value, per-chunk history)."""
    chunk = min(config.chunk, config.n_samples)
    n_chunks = -(-config.n_samples // chunk)
    d = lower.shape[0]
    _, u = rng.uniform(rng.philox_state(key), (n_chunks, chunk, d))
    # The clip guards float round-off of lower + u * span against the upper bound.
    designs = jnp.clip(lower + u * (upper - lower), lower, upper)
    values = jax.lax.map(lambda x: evaluate(objective, x), designs).reshape(-1)
    # The last chunk may be padded past n_samples; padded rows must never be returned.
    values = jnp.where(jnp.arange(values.shape[0]) < config.n_samples, values, -jnp.inf)
    i = jnp.argmax(values)
    history = jax.lax.cummax(values.reshape(n_chunks, chunk).max(axis=1))
    return designs.reshape(-1, d)[i], values[i], history


_random_run_jit = jax.jit(_random_run, static_argnames=("config",))


@dataclass(frozen=True)
class RandomSearch:
    """Best of ``n_samples`` uniform designs (maximises)."""

    config: RandomSearchConfig = RandomSearchConfig()
    name: str = "random"

    def optimise(
        self,
        objective: Objective,
        lower: jax.Array | np.ndarray,
        upper: jax.Array | np.ndarray,
        key: jax.Array,
    ) -> OptimiserResult:
        """Evaluate the samples in one jitted call; ``history`` is the running best per chunk."""
        lo, hi = validate_bounds(lower, upper)
        fn = as_partial(objective)
        t0 = time.perf_counter()
        best, best_f, hist = jax.device_get(
            _random_run_jit(fn, to_device(lo), to_device(hi), key, config=self.config)
        )
        return OptimiserResult(
            best_design=np.asarray(best),
            best_value=float(best_f),
            evaluations=self.config.n_samples,
            history=np.asarray(hist),
            wall_s=time.perf_counter() - t0,
        )
