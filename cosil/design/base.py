"""Shared pieces of the design optimisers: the result record, the interface and input checks.

Every optimiser *maximises* a batched objective ``f(designs[n, d]) -> values[n]`` over the box
``[lower, upper]``. Objectives are pure JAX functions; optimisers evaluate a whole population in
one call. Non-finite objective values are treated as ``-inf`` so a NaN from a diverged critic can
never be selected as the best design.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import jax
import jax.numpy as jnp
import numpy as np
from jax.tree_util import Partial

Objective = Callable[[jax.Array], jax.Array]
"""A batched objective: designs ``[n, d]`` -> values ``[n]`` (higher is better)."""


@dataclass(frozen=True)
class OptimiserResult:
    """What one optimiser run found.

    Attributes:
        best_design: the best design seen, shape ``(d,)``, inside ``[lower, upper]``.
        best_value: objective value of ``best_design`` (``-inf`` if every value was non-finite).
        evaluations: number of designs evaluated (rows passed to the objective, padding excluded).
        history: best value seen so far after each iteration, shape ``(iterations,)``.
        wall_s: wall-clock seconds of the run, including any JIT compilation it triggered.
        positions: optional per-iteration populations ``[iterations, n, d]`` (PSO with
            ``record_positions=True``); ``None`` otherwise.
        final_positions: the last population ``[n, d]`` where the optimiser has one (PSO's
            final swarm); ``None`` otherwise.
    """

    best_design: np.ndarray
    best_value: float
    evaluations: int
    history: np.ndarray
    wall_s: float
    positions: np.ndarray | None = None
    final_positions: np.ndarray | None = None


@runtime_checkable
class Optimiser(Protocol):
    """Interface shared by PSO, random search and CMA-ES."""

    name: str

    def optimise(
        self,
        objective: Objective,
        lower: jax.Array | np.ndarray,
        upper: jax.Array | np.ndarray,
        key: jax.Array,
    ) -> OptimiserResult:
        """Maximise ``objective`` over ``[lower, upper]``, seeded by ``key``."""
        ...


def validate_bounds(
    lower: jax.Array | np.ndarray | list[float], upper: jax.Array | np.ndarray | list[float]
) -> tuple[np.ndarray, np.ndarray]:
    """Check the box and return it as float32 numpy arrays of shape ``(d,)``.

    Raises ``ValueError`` naming the field for wrong shapes, non-finite values or
    ``lower >= upper`` (a zero-width dimension would make the uniform sampling degenerate).
    """
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    for name, arr in (("lower", lo), ("upper", hi)):
        if arr.ndim != 1 or arr.shape[0] < 1:
            raise ValueError(
                f"{name} must be a 1-d array with at least one entry, got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite (no NaN or inf), got {arr.tolist()}")
    if lo.shape != hi.shape:
        raise ValueError(f"lower and upper must have the same shape, got {lo.shape} and {hi.shape}")
    bad = np.nonzero(lo >= hi)[0]
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"lower must be < upper in every dimension; dimension {i} has lower={lo[i]} >= "
            f"upper={hi[i]}"
        )
    return lo.astype(np.float32), hi.astype(np.float32)


def as_partial(objective: Objective) -> Partial:
    """Wrap an objective as a ``jax.tree_util.Partial`` so it can be a *traced* jit argument.

    A ``Partial``'s function is static (hashed) while its bound arguments are pytree leaves, so
    an objective built as ``Partial(fn, params)`` re-uses the compiled optimiser when only the
    parameters change (every design step of Algorithm 1); a plain closure is wrapped with no
    leaves and recompiles only when a new function object is passed.
    """
    if not callable(objective):
        raise ValueError(f"objective must be callable, got {type(objective).__name__}")
    return objective if isinstance(objective, Partial) else Partial(objective)


def finite_or_neg_inf(values: jax.Array) -> jax.Array:
    """Replace NaN by ``-inf`` so a diverged evaluation never becomes the best design."""
    return jnp.where(jnp.isnan(values), -jnp.inf, values)


def evaluate(objective: Objective, designs: jax.Array) -> jax.Array:
    """Call the objective on a population and check its output shape at trace time."""
    values = objective(designs)
    expected = (designs.shape[0],)
    if values.shape != expected:
        raise ValueError(
            f"objective must map designs {designs.shape} to values of shape {expected}, "
            f"got {values.shape}"
        )
    return finite_or_neg_inf(values.astype(jnp.float32))


def check_int(field: str, value: object, minimum: int) -> None:
    """Raise ``ValueError`` unless ``value`` is an int ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{field} must be an integer >= {minimum}, got {value!r}")


def check_float(
    field: str,
    value: object,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite real in the given range."""
    ok = isinstance(value, int | float | np.floating | np.integer) and not isinstance(value, bool)
    ok = ok and math.isfinite(float(value))  # type: ignore[arg-type]
    if ok:
        v = float(value)  # type: ignore[arg-type]
        ok = (v > low if low_open else v >= low) and v <= high
    if not ok:
        lo_br = "(" if low_open else "["
        raise ValueError(f"{field} must be a finite number in {lo_br}{low}, {high}], got {value!r}")
