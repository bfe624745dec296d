"""Checks of what a robot is given, with errors that name the robot, the field and what is
allowed: its keyword options (marker sets, the design box), each design vector and the
robot class's own declarations (stock design, design box, geometry and marker sites)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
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


# ---------------------------------------------------------- a robot class's own declarations
#: How far ``_geometry(stock_design)`` may be from the model's number: the formulas' rounding
#: (0.45 / 2 against the XML's 0.225), far below any length a design changes.
STOCK_ATOL = 1e-9


def design_space(
    env: Any, stock: NDArray[np.float64], bounds: tuple[float, float], default: tuple
) -> spaces.Box:
    """``env._design_box(stock, *bounds)`` as a Box, or ValueError naming the robot class and
    what is wrong: a ``stock_design`` of another length than ``design_names``, a box of another
    length, with low > high or a bound not finite, a stock design outside it, or ``bounds``
    other than ``default`` that the box does not depend on (an absolute box)."""
    cls, names = type(env).__name__, tuple(env.design_names)
    if stock.ndim != 1 or stock.size != len(names):
        raise ValueError(
            f"{cls}: stock_design = {tuple(env.stock_design)} has {stock.size} values and "
            f"design_names = {names} {len(names)}; allowed: one stock value per design parameter"
        )
    low, high = _box_arrays(env, stock, bounds)
    for i, name in enumerate(names):
        if not (np.isfinite(low[i]) and np.isfinite(high[i]) and low[i] <= high[i]):
            raise ValueError(
                f"{cls}: the design box of {name} (design[{i}]) is [{low[i]:.6g}, "
                f"{high[i]:.6g}]; allowed: finite bounds with low <= high (_design_box)"
            )
        slack = BOUND_RTOL * max(abs(low[i]), abs(high[i]))
        if not low[i] - slack <= stock[i] <= high[i] + slack:
            raise ValueError(
                f"{cls}: stock_design[{i}] ({name}) = {stock[i]:.6g} is outside its design box "
                f"[{low[i]:.6g}, {high[i]:.6g}]; the stock design must lie in the box"
            )
    if tuple(bounds) != tuple(default):
        ref_low, ref_high = _box_arrays(env, stock, default)
        if np.array_equal(low, ref_low) and np.array_equal(high, ref_high):
            raise ValueError(
                f"{env.robot}: design_bounds={tuple(bounds)!r} is not allowed: {cls}._design_box "
                f"gives an absolute box (low {low.tolist()}, high {high.tolist()}) that does not "
                f"depend on design_bounds; leave design_bounds at {tuple(default)}"
            )
    return spaces.Box(low, high, dtype=np.float64)


def _box_arrays(env: Any, stock: NDArray[np.float64], bounds: tuple) -> tuple[NDArray, NDArray]:
    """``env._design_box(stock, *bounds)``, a Box or a ``(low, high)`` pair, as two vectors."""
    cls, names = type(env).__name__, tuple(env.design_names)
    try:
        box = env._design_box(stock, *bounds)
    except ValueError as err:  # e.g. Gymnasium's Box refusing low > high, naming no robot
        raise ValueError(f"{cls}._design_box: {err} (design parameters {names})") from None
    low, high = (box.low, box.high) if isinstance(box, spaces.Box) else box
    low, high = (np.asarray(b, dtype=np.float64) for b in (low, high))
    if low.shape != (len(names),) or high.shape != (len(names),):
        raise ValueError(
            f"{cls}._design_box: low {low.tolist()} and high {high.tolist()} must each hold "
            f"{len(names)} values, one per design parameter {names}"
        )
    return low, high


def check_stock_geometry(
    cls: str, model: dict[Any, NDArray[np.float64]], formula: dict[Any, NDArray[np.float64]]
) -> None:
    """ValueError unless ``_geometry(stock_design)`` (``formula``) gives the spec's own numbers
    (``model``): every design is written as the model's number plus the formula's change from
    the stock design, so a stock design that is not the model's offsets every body."""
    for key, value in formula.items():
        f = np.asarray(value, dtype=np.float64)
        if f.shape != model[key].shape or not np.all(np.abs(f - model[key]) <= STOCK_ATOL):
            raise ValueError(
                f"{cls}: _geometry(stock_design) gives {key!r} = {_numbers(f)}, the model has "
                f"{_numbers(model[key])}; stock_design must reproduce the model (or the model "
                "built for it in _load_spec)"
            )


def _numbers(a: NDArray[np.float64]) -> str:
    return "[" + ", ".join(f"{x:.9g}" for x in np.ravel(a)) + "]"


def check_marker_sites(cls: str, markers: list[Any], spec_sites: Any) -> None:
    """ValueError naming the marker whose site or base names no site of the model."""
    sites = [s.name for s in spec_sites]
    for m in markers:
        for role in ("site", "base"):
            if getattr(m, role) not in sites:
                raise ValueError(
                    f"{cls}._markers: {m!r} has {role} = {getattr(m, role)!r}, which names no "
                    f"site of the model; its sites: {sorted(sites)}"
                )


def check_limbs(cls: str, markers: list[Any], limbs: dict[str, float]) -> None:
    """ValueError naming the limbs markers normalise by that ``_limb_lengths`` does not give."""
    if unknown := sorted({m.limb for m in markers} - set(limbs)):
        raise ValueError(
            f"{cls}: markers normalise by limbs {unknown} that _limb_lengths does not return "
            f"(it returns {sorted(limbs)})"
        )


def check_obs_size(robot: str, structure: dict[str, int], n_obs: int) -> None:
    """ValueError unless the observation's parts add up to its size."""
    if sum(structure.values()) != n_obs:
        raise ValueError(
            f"{robot}: observation_structure {structure} does not add up to the observation "
            f"size {n_obs}"
        )
