"""Checks of what a robot is given, with errors that name the robot, the field and what is
allowed: its keyword options (marker sets, the design box) and each design vector."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Relative tolerance at the design bounds: a bound such as 0.2 x 0.2 = 0.04000000000000001
#: must accept the 0.04 a user reads off a report, and is then clipped onto the bound.
BOUND_RTOL = 1e-9


def check_options(
    robot: str, marker_kinds: tuple[str, ...], markers: tuple[str, ...], bounds: Any
) -> None:
    """ValueError unless ``markers`` is a non-empty subset of ``marker_kinds`` and the design
    box ``bounds`` (multiples of the stock design) satisfies 0 < low < 1 <= high."""
    unknown = [m for m in markers if m not in marker_kinds]
    if not markers or unknown:
        raise ValueError(
            f"{robot}: markers={markers!r} is not allowed; choose a non-empty subset "
            f"of {marker_kinds}"
        )
    lo, hi = bounds
    if not (0 < lo < 1 <= hi):
        raise ValueError(
            f"{robot}: design_bounds={bounds!r} must satisfy 0 < low < 1 <= high "
            "(multiples of the stock design)"
        )


def checked_design(
    design: Any,
    *,
    robot: str,
    names: tuple[str, ...],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    rtol: float = BOUND_RTOL,
) -> NDArray[np.float64]:
    """The design as a float64 vector clipped to [low, high], or ValueError naming robot,
    index, value and bound. Values within ``rtol`` (relative) of a bound count as on it."""
    xi = np.asarray(design, dtype=np.float64)
    if xi.ndim != 1 or xi.size != len(names):
        raise ValueError(f"{robot}: a design has {len(names)} values {names}, got shape {xi.shape}")
    slack = rtol * np.maximum(np.abs(low), np.abs(high))
    for i, v in enumerate(xi):
        if not np.isfinite(v):
            raise ValueError(
                f"{robot}: design[{i}] ({names[i]}) is {v}; allowed: a number in its bounds "
                f"[{low[i]:.6g}, {high[i]:.6g}]"
            )
        if not low[i] - slack[i] <= v <= high[i] + slack[i]:
            raise ValueError(
                f"{robot}: design[{i}] ({names[i]}) = {v:.6g} is outside its bounds "
                f"[{low[i]:.6g}, {high[i]:.6g}]"
            )
    return np.clip(xi, low, high)
