"""The per-design score used to rank and report designs."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["design_score"]


def design_score(returns: Sequence[float] | np.ndarray, top_fraction: float = 0.2) -> float:
    """Mean of the best ``top_fraction`` of a design's episode returns (paper Fig. 1/4: "the
    20% best episodes"); the authors' notebook used 0.3.

    The count is ``ceil(top_fraction * n)`` and at least one, so with 10 episodes the best 2
    count and with 3 episodes the best 1.
    """
    if (
        isinstance(top_fraction, bool)
        or not isinstance(top_fraction, int | float)
        or not 0.0 < top_fraction <= 1.0
    ):
        raise ValueError(f"top_fraction = {top_fraction!r}; allowed: a number in (0, 1]")
    r = np.asarray(returns, dtype=np.float64)
    if r.ndim != 1 or r.size == 0:
        raise ValueError(
            f"returns has shape {r.shape}; allowed: a non-empty 1-D sequence of episode returns"
        )
    if not np.all(np.isfinite(r)):
        bad = int(np.flatnonzero(~np.isfinite(r))[0])
        raise ValueError(f"returns[{bad}] = {r[bad]}; allowed: finite numbers")
    # round() first: 0.2 * 15 is 3.0000000000000004 in floating point, which must give 3.
    k = max(1, math.ceil(round(top_fraction * r.size, 9)))
    return float(np.mean(np.sort(r)[-k:]))
