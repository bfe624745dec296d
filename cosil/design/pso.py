"""Global-best particle swarm optimisation (the paper's Morph-Opt, Sec. 3.5), fully jitted.

The update follows pyswarms' ``GlobalBestPSO`` (what the authors used):

    v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x),    x <- x + v,    r1, r2 ~ U[0, 1)^d

with personal bests ``pbest`` and the swarm's best ``gbest``, here *maximising* the objective.
The whole run is one ``jax.lax.scan`` inside one compiled function, with one objective call on
all particles per iteration (the authors' code evaluated one particle at a time).

Differences from pyswarms, each a config field:

* ``boundary="periodic"`` as pyswarms (the authors' setting): a particle that overshoots a bound
  re-enters from the far side. With ``"clip"`` (pyswarms' ``"nearest"``) every particle pushed
  out lands exactly on the bound; since the critic extrapolates outside the designs it has seen,
  the swarm then collapses onto one corner of the box, design after design (measured in
  ``docs/results/``), where the paper's designs keep changing. Velocities are left unmodified
  at a bound, as pyswarms does.
* Initial velocities are ``U(-s, s) * (upper - lower)`` with ``s = velocity_init`` (default 0.1)
  instead of pyswarms' ``U[0, 1)`` in absolute units (``velocity_start="pyswarms"``, the
  authors'): the latter depends on the units of the design (a HalfCheetah box is ~0.2 wide, so
  it moves every particle several box widths in one direction on the first step); scaling by
  the box width and centring on zero removes the bias.
* The swarm is evaluated at its initial positions and after each of the ``iterations`` moves,
  i.e. ``n_particles * (iterations + 1)`` evaluations; pyswarms' last move is never evaluated.
* Random numbers come from a Philox generator seeded by the JAX key (``cosil.design.rng``),
  not numpy's global state: same key, same backend -> bit-identical run.
* Values are maximised, and a NaN value counts as ``-inf`` (never a personal or global best).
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
from cosil.ranges import AT_LEAST_0, AT_LEAST_1, check_fields

BOUNDARY_MODES = ("clip", "periodic")
VELOCITY_STARTS = ("box", "pyswarms")


@dataclass(frozen=True)
class PSOConfig:
    """Global-best PSO settings; defaults are the authors' pyswarms options
    (``docs/authors-code.md``) but for the initial velocities (the module docstring says why).
    Each field's meaning is its ``help`` metadata; ``name`` is its short command-line name."""

    n_particles: int = field(
        default=700,
        metadata={
            "help": "PSO swarm size (authors: 700)",
            "name": "particles",
            "range": AT_LEAST_1,
        },
    )
    iterations: int = field(
        default=250,
        metadata={
            "help": "PSO velocity/position updates after the initial evaluation (250)",
            "range": AT_LEAST_0,
        },
    )
    c1: float = field(
        default=0.5,
        metadata={
            "help": "PSO cognitive coefficient: pull to a particle's best",
            "range": AT_LEAST_0,
        },
    )
    c2: float = field(
        default=0.3,
        metadata={"help": "PSO social coefficient: pull to the best", "range": AT_LEAST_0},
    )
    w: float = field(default=0.9, metadata={"help": "PSO inertia weight", "range": AT_LEAST_0})
    velocity_init: float = field(
        default=0.1,
        metadata={
            "help": "PSO initial velocities: U(-s, s) times the box width, s = this",
            "range": AT_LEAST_0,
        },
    )
    velocity_start: Literal["box", "pyswarms"] = field(
        default="box",
        metadata={
            "help": "PSO initial velocities: box (U(-s, s) times the box width, s = "
            "velocity_init) or pyswarms (U[0, 1) in design units, the authors')"
        },
    )
    boundary: Literal["clip", "periodic"] = field(
        default="periodic",
        metadata={"help": "PSO bounds: periodic (pyswarms, the authors') or clip to the bound"},
    )
    record_positions: bool = field(
        default=False,
        metadata={"help": "PSO also returns every iteration's positions (memory: iters x n x d)"},
    )

    def __post_init__(self) -> None:
        check_fields(self)
        if self.boundary not in BOUNDARY_MODES:
            raise ValueError(f"boundary must be one of {BOUNDARY_MODES}, got {self.boundary!r}")
        if self.velocity_start not in VELOCITY_STARTS:
            raise ValueError(
                f"velocity_start must be one of {VELOCITY_STARTS}, got {self.velocity_start!r}"
            )
        if not isinstance(self.record_positions, bool):
            raise ValueError(f"record_positions must be a bool, got {self.record_positions!r}")


def _apply_boundary(x: jax.Array, lower: jax.Array, upper: jax.Array, mode: str) -> jax.Array:
    """Map positions back into the box."""
    if mode == "clip":
        return jnp.clip(x, lower, upper)
    # Periodic: wrap the excess around the box; the final clip only guards float round-off.
    return jnp.clip(lower + jnp.mod(x - lower, upper - lower), lower, upper)


def _pso_run(
    objective: Partial, lower: jax.Array, upper: jax.Array, key: jax.Array, config: PSOConfig
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array | None, jax.Array]:
    """The whole PSO run; returns (best design, best value, history, positions or None,
    final swarm)."""
    n, d = config.n_particles, lower.shape[0]
    span = upper - lower
    state, u = rng.uniform(rng.philox_state(key), (2, n, d))
    x = jnp.clip(lower + u[0] * span, lower, upper)
    if config.velocity_start == "pyswarms":  # its default velocity clamp (0, 1), absolute
        v = u[1]
    else:
        v = (2.0 * u[1] - 1.0) * config.velocity_init * span
    f = evaluate(objective, x)
    g_idx = jnp.argmax(f)

    def step(carry, _):
        state, x, v, pbest, pbest_f, gbest, gbest_f = carry
        state, r = rng.uniform(state, (2, n, d))
        r1, r2 = r[0], r[1]
        v = config.w * v + config.c1 * r1 * (pbest - x) + config.c2 * r2 * (gbest - x)
        x = _apply_boundary(x + v, lower, upper, config.boundary)
        f = evaluate(objective, x)
        improved = f > pbest_f
        pbest = jnp.where(improved[:, None], x, pbest)
        pbest_f = jnp.where(improved, f, pbest_f)
        i = jnp.argmax(pbest_f)
        # gbest is always some particle's pbest, so the best pbest is the running best.
        gbest, gbest_f = pbest[i], pbest_f[i]
        out = (gbest_f, x) if config.record_positions else (gbest_f, None)
        return (state, x, v, pbest, pbest_f, gbest, gbest_f), out

    init = (state, x, v, x, f, x[g_idx], f[g_idx])
    (_, x_end, *_, gbest, gbest_f), (hist, xs) = jax.lax.scan(
        step, init, None, length=config.iterations
    )
    history = jnp.concatenate([f[g_idx][None], hist])
    positions = jnp.concatenate([x[None], xs]) if config.record_positions else None
    return gbest, gbest_f, history, positions, x_end


# One compiled function per (config, objective function, shapes); a Partial objective's bound
# arrays are traced, so new critic parameters do not recompile.
_pso_run_jit = jax.jit(_pso_run, static_argnames=("config",))


@dataclass(frozen=True)
class PSO:
    """Global-best PSO optimiser (maximises)."""

    config: PSOConfig = PSOConfig()
    name: str = "pso"

    def lowered(
        self,
        objective: Objective,
        lower: jax.Array | np.ndarray,
        upper: jax.Array | np.ndarray,
        key: jax.Array,
    ) -> jax.stages.Lowered:
        """The lowered run (``.compile()`` it to time compilation or read its cost analysis)."""
        lo, hi = validate_bounds(lower, upper)
        return _pso_run_jit.lower(
            as_partial(objective), to_device(lo), to_device(hi), key, config=self.config
        )

    def optimise(
        self,
        objective: Objective,
        lower: jax.Array | np.ndarray,
        upper: jax.Array | np.ndarray,
        key: jax.Array,
    ) -> OptimiserResult:
        """Run the swarm; same key, objective and bounds give the identical result.

        The first call for a new (config, objective function, shapes) compiles, and its
        ``wall_s`` includes that; later calls with new bound arrays reuse the executable.
        """
        lo, hi = validate_bounds(lower, upper)
        fn = as_partial(objective)
        t0 = time.perf_counter()
        best, best_f, hist, pos, swarm = _pso_run_jit(
            fn, to_device(lo), to_device(hi), key, config=self.config
        )
        best, best_f, hist, swarm = jax.device_get((best, best_f, hist, swarm))
        pos = None if pos is None else np.asarray(pos)
        wall = time.perf_counter() - t0
        return OptimiserResult(
            best_design=np.asarray(best),
            best_value=float(best_f),
            evaluations=self.config.n_particles * (self.config.iterations + 1),
            history=np.asarray(hist),
            wall_s=wall,
            positions=pos,
            final_positions=np.asarray(swarm),
        )
