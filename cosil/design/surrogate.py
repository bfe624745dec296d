"""The design-optimisation objective of Eq. (14): the population agent's critics as a surrogate.

For a candidate design xi the value is the mean over start states s0 ~ p(s0 | xi) of
``(1 - omega_opt) min_j Q_j^RL + omega_opt min_j Q_j^IL`` at the policy's deterministic action.
The start states are observations recorded under earlier designs (R0), each moved to xi: its
design entries replaced by xi and, with the robot's start-state rule, every other
design-dependent entry (the start height) set to xi's own start state. The critic/policy
evaluation is supplied by the agent as ``q_fn(obs[k, obs_dim]) -> (min_q_rl[k], min_q_il[k])``.
:func:`surrogate_rank_corr` checks the surrogate against the scores the designs trained so far
realised.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.tree_util import Partial

from cosil.agents.transfer import to_device
from cosil.design.base import check_float, check_int

QFn = Callable[[jax.Array], tuple[jax.Array, jax.Array | None]]
"""obs ``[k, obs_dim]`` -> (min over the twin RL critics ``[k]``, same for IL or ``None``)."""


def replace_design(start_obs: jax.Array, designs: jax.Array, start: int, stop: int) -> jax.Array:
    """Pair every design with every start observation: ``[n, m, obs_dim]``, design swapped in."""
    n, m = designs.shape[0], start_obs.shape[0]
    obs = jnp.broadcast_to(start_obs[None], (n, m, start_obs.shape[1]))
    return obs.at[:, :, start:stop].set(
        jnp.broadcast_to(designs[:, None, :].astype(obs.dtype), (n, m, stop - start))
    )


@dataclass(frozen=True)
class _Eq14:
    """Hashable objective body, so equal settings share one compiled optimiser across steps.
    ``rule`` (a :mod:`cosil.envs.start_states` rule, or None) moves each start observation to
    the candidate design's own start state before the critics see it."""

    start: int
    stop: int
    omega_opt: float
    chunk: int | None
    rule: Any = None

    def states(self, start_obs: jax.Array, designs: jax.Array) -> jax.Array:
        """Every design paired with every start state: ``[n * m, obs_dim]``."""
        obs = replace_design(start_obs, designs, self.start, self.stop)
        if self.rule is not None:
            old = start_obs[None, :, self.start : self.stop]
            obs = self.rule(jnp, obs, old, designs[:, None, :].astype(obs.dtype))
        return obs.reshape(designs.shape[0] * start_obs.shape[0], -1)

    def terms(
        self, q_fn: QFn, start_obs: jax.Array, designs: jax.Array
    ) -> tuple[jax.Array, jax.Array | None]:
        """Q_RL and Q_IL of each design, averaged over the start states (one q_fn call)."""
        n, m = designs.shape[0], start_obs.shape[0]
        q_rl, q_il = q_fn(self.states(start_obs, designs))
        il = None if q_il is None else jnp.reshape(q_il, (n, m)).mean(axis=1)
        return jnp.reshape(q_rl, (n, m)).mean(axis=1), il

    def block(self, q_fn: QFn, start_obs: jax.Array, designs: jax.Array) -> jax.Array:
        """Eq. (14) for a block of designs."""
        q_rl, q_il = self.terms(q_fn, start_obs, designs)
        # Branch on the Python weight so a zero-weighted stream is never used (no 0 * inf NaN,
        # and q_fn may return None for IL when omega_opt == 0).
        if self.omega_opt == 0.0:
            return q_rl
        if q_il is None:
            raise ValueError("q_fn returned None for min_q_il but omega_opt > 0 needs it")
        if self.omega_opt == 1.0:
            return q_il
        return (1.0 - self.omega_opt) * q_rl + self.omega_opt * q_il  # Eq. (14)

    def __call__(self, q_fn: QFn, start_obs: jax.Array, designs: jax.Array) -> jax.Array:
        if designs.ndim != 2 or designs.shape[1] != self.stop - self.start:
            raise ValueError(
                f"designs must have shape [n, {self.stop - self.start}] to fill the design slice "
                f"[{self.start}:{self.stop}], got {designs.shape}"
            )
        n = designs.shape[0]
        if self.chunk is None or self.chunk >= n:
            return self.block(q_fn, start_obs, designs)
        # Chunked: lax.map runs blocks sequentially, bounding the [chunk * m, hidden] activations.
        n_chunks = -(-n // self.chunk)
        pad = n_chunks * self.chunk - n
        # Pad with copies of the first design (finite values), then drop the padded results.
        padded = jnp.concatenate([designs, jnp.broadcast_to(designs[:1], (pad, designs.shape[1]))])
        blocks = padded.reshape(n_chunks, self.chunk, -1)
        values = jax.lax.map(lambda b: self.block(q_fn, start_obs, b), blocks)
        return values.reshape(-1)[:n]


def design_objective(
    q_fn: QFn,
    start_obs: jax.Array | np.ndarray,
    design_slice: slice | tuple[int, int],
    omega_opt: float,
    chunk: int | None = None,
    rule: Any = None,
) -> Partial:
    """Build the batched Eq. (14) objective ``f(designs[n, d]) -> [n]`` (higher is better).

    Args:
        q_fn: population agent's ``obs -> (min_q_rl, min_q_il)`` at its deterministic action.
            Pass a ``jax.tree_util.Partial`` binding the network parameters so that a new step
            with new parameters re-uses the compiled optimiser; a plain function also works.
        start_obs: start observations ``[m, obs_dim]`` (the R0 buffer sample), design included.
        design_slice: where the design sits in an observation (the authors append it at the
            end): a ``slice`` with step 1 or ``(start, stop)``; negative indices are allowed.
        omega_opt: weight of the self-imitation critic in [0, 1]; 0 is Co-Adaptation's objective.
        chunk: if set, evaluate particles ``chunk`` at a time (``lax.map``) to bound memory when
            there are many start states (the authors' CoSIL code used 256).
        rule: how a start observation moves to a candidate design's own start state (the
            robot's ``start_obs_rule()``, Eq. 14's s0 ~ p(s0 | xi)); None: only the design
            entries are replaced.
    """
    if not callable(q_fn):
        raise ValueError(f"q_fn must be callable, got {type(q_fn).__name__}")
    obs = jnp.asarray(start_obs, dtype=jnp.float32)
    if obs.ndim != 2 or obs.shape[0] < 1:
        raise ValueError(f"start_obs must have shape [m >= 1, obs_dim], got {obs.shape}")
    if isinstance(design_slice, slice):
        if design_slice.step not in (None, 1):
            raise ValueError(f"design_slice must have step 1, got {design_slice!r}")
        start, stop, _ = design_slice.indices(obs.shape[1])
    elif (
        isinstance(design_slice, tuple)
        and len(design_slice) == 2
        and all(isinstance(i, int) for i in design_slice)
    ):
        start, stop, _ = slice(*design_slice).indices(obs.shape[1])
    else:
        raise ValueError(f"design_slice must be a slice or (start, stop), got {design_slice!r}")
    if stop <= start:
        raise ValueError(
            f"design_slice must select at least one of the {obs.shape[1]} observation entries, "
            f"got {design_slice!r}"
        )
    check_float("omega_opt", omega_opt, 0.0, 1.0)
    if chunk is not None:
        check_int("chunk", chunk, 1)
    q = q_fn if isinstance(q_fn, Partial) else Partial(q_fn)
    return Partial(_Eq14(start, stop, float(omega_opt), chunk, rule), q, obs)


@jax.jit
def _term_means(objective: Partial, designs: jax.Array) -> tuple[jax.Array, jax.Array | None]:
    eq14, (q_fn, start_obs) = objective.func, objective.args
    return eq14.terms(q_fn, start_obs, designs)


def surrogate_terms(objective: Partial, designs: np.ndarray) -> dict[str, np.ndarray]:
    """Eq. (14)'s two weighted terms for each of ``designs [n, d]``, from an objective built by
    :func:`design_objective`: ``rl_term = (1 - omega_opt) Q_RL`` and ``il_term = omega_opt
    Q_IL`` (each the mean over the start states; ``il_term`` is 0 when omega_opt is 0)."""
    eq14 = objective.func
    if not isinstance(eq14, _Eq14):
        raise ValueError("surrogate_terms needs an objective made by design_objective")
    w = eq14.omega_opt
    rl, il = jax.device_get(_term_means(objective, to_device(designs, np.float32)))
    rl_term = (1.0 - w) * np.asarray(rl, np.float64)
    il_term = w * np.asarray(il, np.float64) if (il is not None and w > 0) else np.zeros_like(rl)
    return {"rl_term": rl_term, "il_term": il_term}


def surrogate_split(objective: Partial, design: np.ndarray, swarm: np.ndarray | None) -> dict:
    """Which stream chose the design: Eq. 14's (1 - omega_opt) Q_RL and omega_opt Q_IL at
    ``design``, and their spread (std) over the optimiser's final population."""
    # one evaluation of the chosen design and the final swarm together
    designs = design[None] if swarm is None else np.concatenate([design[None], swarm])
    terms = surrogate_terms(objective, designs)
    split = {
        "omega_opt": float(objective.func.omega_opt),
        "rl_term": float(terms["rl_term"][0]),
        "il_term": float(terms["il_term"][0]),
    }
    if swarm is not None:
        split["rl_term_swarm_std"] = float(np.std(terms["rl_term"][1:]))
        split["il_term_swarm_std"] = float(np.std(terms["il_term"][1:]))
    return split


def surrogate_rank_corr(objective: Partial, designs: np.ndarray, scores: np.ndarray) -> dict:
    """Spearman's correlation between Eq. (14) at ``designs [n, d]`` (the designs trained so
    far) and their realised ``scores [n]``: does the surrogate rank designs as training did?
    ``surrogate_rank_corr`` is None below 3 designs or where either side is constant."""
    n = len(designs)
    corr = None
    if n >= 3:
        values = np.asarray(jax.device_get(_values(objective, to_device(designs, np.float32))))
        scores = np.asarray(scores, np.float64)
        if np.ptp(values) > 0 and np.ptp(scores) > 0 and np.all(np.isfinite(values)):
            import scipy.stats  # lazy: importing it costs every cosil process about a second

            corr = float(scipy.stats.spearmanr(values, scores).statistic)
    return {"surrogate_rank_corr": corr, "surrogate_rank_n": n}


@jax.jit
def _values(objective: Partial, designs: jax.Array) -> jax.Array:
    return objective(designs)
