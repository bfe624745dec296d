"""How a robot's start observation depends on its design: Eq. (14)'s s0 ~ p(s0 | xi).

Eq. (14) averages the critics over the start states *of the candidate design*. The optimiser
has start observations recorded under other designs (R0); a rule moves one of them to a
candidate: the same reset noise, every design-dependent entry that of the candidate. Rules are
pure functions of arrays, written against an array namespace ``xp`` (``numpy`` for tests,
``jax.numpy`` inside the compiled optimiser), and hashable, so the optimiser compiles once:

``rule(xp, obs[..., D], old[..., d], new[..., d]) -> obs[..., D]``

with ``old`` the design the observation was recorded under and ``new`` the candidate (the
design entries themselves are replaced by the caller). Robots return theirs from
:meth:`cosil.envs.base.CoDesignEnv.start_obs_rule`.

* :class:`RootHeightShift` - the start height keeps the lowest geom at the stock clearance
  (``CoDesignEnv.set_design``); for robots whose geoms' lowest points are affine in the design
  (HalfCheetah, Walker, Humanoid, the example Hopper) the height is exact:
  ``z(new) = z(old) + low(old) - low(new)``, ``low(xi) = min_g (A_g xi + b_g)``, identified
  from the compiled model by :func:`root_height_rule`. It can also carry fitted entries.
* :class:`FittedEntries` - entries with no closed form the optimiser can compile (Humanoid's
  centre-of-mass-based inertias): a least-squares polynomial in the design, its measured
  error reported by the tests.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cosil.envs.base import CoDesignEnv, StartObsRule

__all__ = [
    "FittedEntries",
    "RootHeightShift",
    "StartObsRule",
    "fitted_entries",
    "polynomial_features",
    "root_height_rule",
    "set_entries",
]

#: Largest deviation from affinity (m) accepted when identifying a robot's lowest points.
AFFINE_TOL = 1e-9


def set_entries(xp: Any, obs: Any, index: Any, value: Any) -> Any:
    """``obs`` with ``obs[..., index] = value``, for numpy and for traced jax arrays."""
    if hasattr(obs, "at"):
        return obs.at[..., index].set(value)
    out = np.array(obs, copy=True)
    out[..., index] = value
    return out


def polynomial_features(xp: Any, x: Any, degree: int) -> Any:
    """Every monomial of the last axis of ``x`` up to ``degree`` (1 first): a polynomial's
    terms."""
    terms = [xp.ones(x.shape[:-1], dtype=x.dtype)]
    for k in range(1, degree + 1):
        for combo in itertools.combinations_with_replacement(range(x.shape[-1]), k):
            term = x[..., combo[0]]
            for i in combo[1:]:
                term = term * x[..., i]
            terms.append(term)
    return xp.stack(terms, axis=-1)


@dataclass(frozen=True)
class FittedEntries:
    """Entries ``indices`` of the start observation as ``noise + f(design)``, ``f`` a polynomial
    of ``degree`` fitted by least squares (``coef[n_terms, len(indices)]`` over
    :func:`polynomial_features`); ``max_error``: its largest error on held-out designs."""

    indices: tuple[int, ...]
    degree: int
    coef: tuple[tuple[float, ...], ...]
    max_error: float

    def shift(self, xp: Any, old: Any, new: Any) -> Any:
        coef = xp.asarray(np.asarray(self.coef, np.float32))
        new_f = polynomial_features(xp, new, self.degree)
        return (new_f - polynomial_features(xp, old, self.degree)) @ coef


@dataclass(frozen=True)
class RootHeightShift:
    """The start height of ``height_index`` follows ``-low(design)``, ``low`` the lowest point
    of the robot's geoms in the start pose: ``min_g (coef[g] . xi + offset[g])``."""

    height_index: int
    coef: tuple[tuple[float, ...], ...]
    offset: tuple[float, ...]
    fitted: FittedEntries | None = None

    def lowest(self, xp: Any, design: Any) -> Any:
        a = xp.asarray(np.asarray(self.coef, np.float32))
        b = xp.asarray(np.asarray(self.offset, np.float32))
        return xp.min(design @ a.T + b, axis=-1)

    def __call__(self, xp: Any, obs: Any, old: Any, new: Any) -> Any:
        shape = np.broadcast_shapes(obs.shape[:-1], old.shape[:-1], new.shape[:-1])
        obs = xp.broadcast_to(obs, shape + obs.shape[-1:])
        z = obs[..., self.height_index] + self.lowest(xp, old) - self.lowest(xp, new)
        obs = set_entries(xp, obs, self.height_index, z)
        if self.fitted is not None:
            index = np.asarray(self.fitted.indices)
            moved = obs[..., index] + self.fitted.shift(xp, old, new)
            obs = set_entries(xp, obs, index, moved)
        return obs


def _geom_lowest(env: CoDesignEnv, design: NDArray[np.float64], qpos: NDArray) -> NDArray:
    env._compile(design)
    return env._geom_lowest_points(qpos)


def root_height_rule(
    env: CoDesignEnv, *, height_index: int, fitted: FittedEntries | None = None
) -> RootHeightShift:
    """Identify ``low(xi)`` of ``env``'s robot from its compiled model: each geom's lowest point
    in the start pose at the stock design and one step along each design axis, checked at
    random designs; ValueError if the robot's geometry is not affine in its design. The env is
    recompiled at its current design afterwards (call ``reset()`` before stepping)."""
    design, qpos = env.design.copy(), env.init_qpos.copy()
    lo, hi = env.design_space.low, env.design_space.high
    stock = env.default_design
    try:
        base = _geom_lowest(env, stock, qpos)
        steps = 0.5 * (hi - lo)
        coef = np.stack(
            [
                (_geom_lowest(env, stock + steps[i] * np.eye(stock.size)[i], qpos) - base)
                / steps[i]
                for i in range(stock.size)
            ],
            axis=1,
        )
        offset = base - coef @ stock
        rng = np.random.default_rng(0)
        for xi in lo + rng.random((3, stock.size)) * (hi - lo):
            err = float(np.max(np.abs(_geom_lowest(env, xi, qpos) - (coef @ xi + offset))))
            if err > AFFINE_TOL:
                raise ValueError(
                    f"{env.robot}: the lowest points of its geoms are not affine in the design "
                    f"(off by {err:.3g} m at {np.round(xi, 4).tolist()}): define "
                    f"{type(env).__name__}.start_obs_rule() yourself (cosil.envs.start_states), "
                    "or use surrogate_states 'swapped' or 'replay'"
                )
    finally:
        env._compile(design)
        env.init_qpos[:] = qpos
        env._needs_reset = True
    return RootHeightShift(
        height_index,
        tuple(map(tuple, coef.tolist())),
        tuple(offset.tolist()),
        fitted,
    )


def fitted_entries(
    env: CoDesignEnv, indices: NDArray[np.int64], *, degree: int = 3, samples: int = 128
) -> FittedEntries:
    """Fit entries ``indices`` of the noise-free start observation as a polynomial of
    ``degree`` in the design over ``samples`` random designs of the box (one model compile
    each), its error measured on ``samples // 2`` others; the env is left at its current design
    (call ``reset()`` before stepping)."""
    design, qpos, qvel = env.design.copy(), env.init_qpos.copy(), env.init_qvel.copy()
    scale = env.height_scale
    lo, hi = env.design_space.low, env.design_space.high
    xs = lo + np.random.default_rng(0).random((samples + samples // 2, lo.size)) * (hi - lo)
    rows = []
    try:
        for xi in xs:
            env.set_design(xi)
            env.set_state(env.init_qpos, env.init_qvel)
            rows.append(env._get_obs()[indices])
    finally:
        env.set_design(design)
        env.init_qpos[:], env.init_qvel[:] = qpos, qvel
        env._height_scale = scale
    features, values = polynomial_features(np, xs, degree), np.asarray(rows)
    coef, *_ = np.linalg.lstsq(features[:samples], values[:samples], rcond=None)
    err = float(np.max(np.abs(features[samples:] @ coef - values[samples:])))
    return FittedEntries(
        tuple(int(i) for i in indices), degree, tuple(map(tuple, coef.tolist())), err
    )
