"""Interval estimates across seeds (Agarwal et al. 2021, "Deep RL at the edge of the
statistical precipice"), computed with the ``rliable`` package.

Every estimate is a plain dict: the point value, a 95% percentile confidence interval from
``reps`` stratified-bootstrap resamples of the runs (``low``/``high``) and ``n``, the number of
runs it rests on. With fewer than two runs a bootstrap interval would only repeat the one value,
so ``low``/``high`` are ``None`` (shown as "n/a"). Non-finite scores are left out. The
bootstrap is seeded (``seed``; rliable draws from numpy's global RNG, which is seeded for the
call and restored after), so a report is reproducible.

:func:`clustered_mean` resamples whole clusters (seeds) instead, with ``scipy.stats.bootstrap``,
since rliable's bootstrap resamples runs, not groups of values.

rliable is imported on first use: it pulls in pandas, seaborn and arch, which take seconds.
The bootstrap is rliable's; the statistic it evaluates on each resample is computed here
(:func:`iqm_statistic`, :func:`improvement_statistic`), with the same arithmetic as
``rliable.metrics`` (equal to the last bit, tested), because SciPy's per-call checks behind
rliable's own made them ~200 times slower: they were most of a report's time.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "CONFIDENCE",
    "DEFAULT_REPS",
    "clustered_mean",
    "iqm",
    "mean_interval",
    "probability_of_improvement",
]

#: Bootstrap resamples per interval: rliable's examples use 2000-50000; 2000 keeps a report of
#: a few robots and methods within seconds while the 2.5%/97.5% percentiles settle to ~1%.
DEFAULT_REPS = 2000
CONFIDENCE = 0.95


def _finite(values: Sequence[float]) -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=np.float64).ravel()
    return arr[np.isfinite(arr)]


def _check_reps(reps: int) -> None:
    if not isinstance(reps, int) or reps < 1:
        raise ValueError(f"bootstrap reps = {reps!r}; allowed: an integer >= 1")


def _estimate(
    scores: Sequence[NDArray[np.float64]], func: Callable[..., float], reps: int, seed: int
) -> dict[str, Any]:
    """``func`` of ``scores`` (each runs x 1 task) with its bootstrap interval where every
    score set has at least two runs."""
    from rliable import library  # lazy: see the module docstring

    point = float(func(*scores))
    out: dict[str, Any] = {"value": point, "low": None, "high": None}
    if min(s.shape[0] for s in scores) < 2:
        return out
    data: Any = scores[0] if len(scores) == 1 else list(scores)
    # rliable's resampling draws from numpy's global RNG (np.random.choice), not from the
    # random_state it passes to arch: seed the global RNG for this call, then put it back.
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            # arch deprecates the RandomState that rliable passes on
            warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
            _, ci = library.get_interval_estimates(
                {"x": data},
                lambda *x: np.array([func(*x)]),
                reps=reps,
                confidence_interval_size=CONFIDENCE,
                random_state=np.random.RandomState(seed),
            )
    finally:
        np.random.set_state(saved)
    out["low"], out["high"] = float(ci["x"][0, 0]), float(ci["x"][1, 0])
    return out


def iqm(values: Sequence[float], *, reps: int = DEFAULT_REPS, seed: int = 0) -> dict[str, Any]:
    """The interquartile mean (25% trimmed mean) of ``values`` with its 95% CI. As in rliable,
    ``floor(n / 4)`` runs are cut from each end, so with fewer than four runs it is the mean."""
    return _aggregate(values, iqm_statistic, reps, seed)


def mean_interval(
    values: Sequence[float], *, reps: int = DEFAULT_REPS, seed: int = 0
) -> dict[str, Any]:
    """The mean of ``values`` with its 95% bootstrap CI."""
    return _aggregate(values, mean_statistic, reps, seed)


def iqm_statistic(scores: NDArray[np.float64]) -> float:
    """``rliable.metrics.aggregate_iqm`` (SciPy's ``trim_mean(scores, 0.25, axis=None)``):
    ``floor(n / 4)`` values cut from each end, the same partition, the same mean."""
    a = np.ravel(scores)
    low = int(0.25 * a.size)
    high = a.size - low
    return float(np.mean(np.partition(a, (low, high - 1))[low:high]))


def mean_statistic(scores: NDArray[np.float64]) -> float:
    """``rliable.metrics.aggregate_mean``: the mean over runs of each task, then over tasks."""
    return float(np.mean(np.mean(scores, axis=0)))


def improvement_statistic(x: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    """``rliable.metrics.probability_of_improvement`` for runs x 1 task: the Mann-Whitney U
    statistic of ``x`` over ``len(x) * len(y)`` (ties count half), 0.5 for equal samples."""
    a, b = x[:, 0], y[:, 0]
    if np.array_equal(a, b):
        return 0.5
    u = np.count_nonzero(a[:, None] > b) + 0.5 * np.count_nonzero(a[:, None] == b)
    return float(u / (a.size * b.size))


def _aggregate(
    values: Sequence[float], func: Callable[..., float], reps: int, seed: int
) -> dict[str, Any]:
    _check_reps(reps)
    x = _finite(values)
    if x.size == 0:
        return {"value": None, "low": None, "high": None, "n": 0}
    return {**_estimate([x[:, None]], func, reps, seed), "n": int(x.size)}


def probability_of_improvement(
    x: Sequence[float], y: Sequence[float], *, reps: int = DEFAULT_REPS, seed: int = 0
) -> dict[str, Any]:
    """P(X > Y) of a run of X over a run of Y (ties count half: the Mann-Whitney U
    statistic over ``len(x) * len(y)``) with its 95% CI, X's and Y's runs resampled
    independently."""
    _check_reps(reps)
    a, b = _finite(x), _finite(y)
    if a.size == 0 or b.size == 0:
        return {"value": None, "low": None, "high": None, "n": int(a.size), "n_other": int(b.size)}
    est = _estimate([a[:, None], b[:, None]], improvement_statistic, reps, seed)
    return {**est, "n": int(a.size), "n_other": int(b.size)}


def clustered_mean(
    clusters: Sequence[Sequence[float]], *, reps: int = DEFAULT_REPS, seed: int = 0
) -> dict[str, Any]:
    """The mean of all values in ``clusters`` (e.g. each seed's per-design differences) with
    its 95% percentile-bootstrap CI from resampling whole clusters with replacement, so values
    of one seed are never treated as independent. ``n``: values, ``n_clusters``: clusters
    with a finite value; no interval with fewer than two clusters."""
    from scipy import stats  # lazy, as rliable

    _check_reps(reps)
    kept = [c for c in (_finite(c) for c in clusters) if c.size]
    sums = np.array([c.sum() for c in kept], dtype=np.float64)
    counts = np.array([c.size for c in kept], dtype=np.float64)
    out: dict[str, Any] = {"value": None, "low": None, "high": None}
    out |= {"n": int(counts.sum()), "n_clusters": len(kept)}
    if not kept:
        return out
    out["value"] = float(sums.sum() / counts.sum())
    if len(kept) < 2:
        return out

    def pooled(s: NDArray, c: NDArray, axis: int = -1) -> NDArray:
        return s.sum(axis=axis) / c.sum(axis=axis)

    with warnings.catch_warnings():
        # identical clusters make a degenerate distribution: its percentiles are still right
        warnings.filterwarnings("ignore", category=stats.DegenerateDataWarning)
        res = stats.bootstrap(
            (sums, counts),
            pooled,
            paired=True,
            vectorized=True,
            n_resamples=reps,
            confidence_level=CONFIDENCE,
            method="percentile",
            rng=np.random.default_rng(seed),
        )
    ci = res.confidence_interval
    out["low"], out["high"] = float(ci.low), float(ci.high)
    return out
