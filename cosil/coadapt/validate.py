"""Validation of a co-design config by its flat names: each error names the field, the value
and what is allowed. A leaf's range is its ``range`` metadata (:mod:`cosil.ranges`), the same
declaration its component checks itself with (in its own names); what spans several fields or
needs the robot is checked here."""

from __future__ import annotations

import math
import typing
from collections.abc import Sequence
from typing import Any

import numpy as np

from cosil.coadapt.fields import Leaf, optional_base, type_error

METHODS = ("cosil", "cosil-no-update", "coadapt", "coil")


def validate(values: dict[str, Any], leaves: Sequence[Leaf]) -> None:
    """Raise ``ValueError`` for the first field of ``values`` (every leaf's flat name) that is
    not allowed."""

    def need(ok: bool, name: str, allowed: str) -> None:
        if not ok:
            raise ValueError(f"{name} = {values[name]!r} is not allowed; {allowed}")

    for leaf in leaves:
        reason = type_error(leaf, values[leaf.name])
        need(reason is None, leaf.name, str(reason))
        _sane_number(values[leaf.name], leaf.name, need)
        if leaf.range is not None:
            integer = _is_int(leaf.kind)
            reason = leaf.range.why_not(values[leaf.name], integer=integer)
            need(reason is None, leaf.name, str(reason))
    _across(values, need)
    _method(values, need)
    _design_sequence(values, need)


def _sane_number(x: Any, name: str, need: Any) -> None:
    """No field is inf/nan, and no integer is so large that numpy or JAX overflow on it."""
    items = x if isinstance(x, tuple | list) else (x,)
    for item in items:
        if isinstance(item, float):
            need(math.isfinite(item), name, "it must be a finite number")
        elif isinstance(item, int) and not isinstance(item, bool):
            need(abs(item) < 2**53, name, "it must be below 2**53")


def _design_sequence(v: dict[str, Any], need: Any) -> None:
    """Replayed designs: enough for every design after the bootstrap, each a design of the
    robot inside its box, and no random designs interleaved. The errors name one design, not
    the whole sequence (hundreds of numbers)."""
    sequence = v["design_sequence"]
    if not sequence:
        return
    held, designs = len(sequence), v["designs"]
    if held < designs:
        raise ValueError(
            f"design_sequence holds {held} design{'s' * (held != 1)}; designs = {designs} "
            f"needs {designs} (set designs to {held} or fewer)"
        )
    need(not v["alternate_random"], "alternate_random", "no random designs with a sequence")
    space = _robot_class(v["robot"])(design_bounds=tuple(v["design_bounds"])).design_space
    bad = _first_outside(sequence, space)
    if bad is not None:
        low, high = (", ".join(f"{x:.6g}" for x in b) for b in (space.low, space.high))
        raise ValueError(
            f"design_sequence[{bad}] = {list(sequence[bad])} is not allowed; it must be "
            f"{space.shape[0]} finite numbers from [{low}] to [{high}] for {v['robot']}"
        )


def _first_outside(sequence: Sequence[Sequence[float]], space: Any) -> int | None:
    """The index of the first design that is not ``space.shape[0]`` finite numbers inside the
    box (as ``space.contains`` judges them, in its dtype), or None; one array for the lot."""
    n = space.shape[0]
    wrong = next((i for i, design in enumerate(sequence) if len(design) != n), None)
    if wrong is not None:
        return wrong
    try:
        values = np.asarray(sequence, np.float64).reshape(len(sequence), n)
    except OverflowError:  # an integer beyond float64: the first design holding one
        return next(i for i, design in enumerate(sequence) if not all(map(_fits, design)))
    with np.errstate(over="ignore", invalid="ignore"):
        cast = values.astype(space.dtype)
        ok = np.isfinite(values).all(axis=1) & ((cast >= space.low) & (cast <= space.high)).all(1)
    return None if ok.all() else int(np.argmin(ok))


def _fits(x: float) -> bool:
    try:
        float(x)
    except OverflowError:
        return False
    return True


def _is_int(kind: Any) -> bool:
    base = optional_base(kind)
    return int in (base, *typing.get_args(base))


def _across(v: dict[str, Any], need: Any) -> None:
    """What spans several fields."""
    need(v["log_std_min"] < v["log_std_max"], "log_std_min", "it must be < log_std_max")
    need(v["buffer_capacity"] >= v["batch_size"], "buffer_capacity", "it must be >= batch_size")
    low, high = v["design_bounds"]
    need(low < 1 <= high, "design_bounds", "it must be LOW HIGH with 0 < LOW < 1 <= HIGH")


def _method(v: dict[str, Any], need: Any) -> None:
    from cosil.envs import ROBOTS, unknown_robot

    if v["robot"] not in ROBOTS:
        raise ValueError(unknown_robot(v["robot"]))
    need(v["method"] in METHODS, "method", f"choose one of {list(METHODS)}")
    method, omega = v["method"], v["omega"]
    if method == "coadapt":
        need(omega == 0 and v["omega_opt"] == 0, "omega", "method coadapt uses omega = 0")
    elif method == "coil":
        need(omega == 1, "omega", "method coil uses only the imitation reward: omega = 1")
    elif omega == 0:
        need(False, "omega", f"method {method} needs omega > 0 (omega = 0 is coadapt)")
    if method in ("cosil-no-update", "coil"):
        need(not v["update_demos"], "update_demos", f"method {method} keeps the initial demos")
    robot_class = _robot_class(v["robot"])
    if v["surrogate_states"] == "candidate":
        from cosil.envs.base import CoDesignEnv

        need(
            robot_class.start_obs_rule is not CoDesignEnv.start_obs_rule,
            "surrogate_states",
            f"{robot_class.__name__} does not say how its start observation depends on its "
            "design: define its start_obs_rule() (cosil.envs.start_states; see "
            "examples/hopper_robot.py), or choose 'swapped' or 'replay'",
        )
    kinds = robot_class.marker_kinds
    need(
        len(v["markers"]) > 0 and set(v["markers"]) <= set(kinds),
        "markers",
        f"choose a non-empty subset of {kinds} for {v['robot']}",
    )


def _robot_class(robot: str) -> Any:
    from gymnasium.envs.registration import load_env_creator

    from cosil.envs import ROBOTS

    return load_env_creator(ROBOTS[robot].entry_point)
