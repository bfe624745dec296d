"""What a decoded checkpoint must hold before a run is restored from it.

A checkpoint whose digest verifies can still hold any tree (a hand-made file, one of another
version): :func:`check_state` compares it with what :func:`cosil.runs.state.run_state` writes and
with the run it would continue (its networks' shapes and dtypes, its buffers' fields, its
design's width), so that a bad tree is that checkpoint's ``ValueError``, the caller's cue to
fall back to an older one, and never a ``KeyError`` in the middle of a restore.
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np

from cosil.coadapt.loop import CoDesignRun, DesignRecord, Progress
from cosil.runs.checkpoint import generator_from_state

__all__ = ["check_counts", "check_state"]

_KEYS = (
    "population", "individual", "sail", "online", "key", "rng", "env_rng", "design", "current",
    "p_rows", "start_obs", "demos", "expert", "recent", "demo_replacements", "progress",
    "designs",
)  # fmt: skip
_BIG = 1 << 62  # counters beyond this are no run's
_HUGE = 1e300  # a number beyond this is no return, score or time a run wrote


def _fail(what: str, value: Any, allowed: str) -> ValueError:
    return ValueError(f"its {what} is {str(value)[:60]!r}; allowed: {allowed}")


def _count(value: Any, what: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < _BIG:
        raise _fail(what, value, "an integer >= 0")
    return value


def _array(value: Any, what: str) -> np.ndarray:
    if not isinstance(value, np.ndarray) or value.dtype.kind not in "biuf":
        raise _fail(what, type(value).__name__, "a numeric array")
    return value


def _leaves_like(saved: Any, template: Any, what: str) -> None:
    want = [np.asarray(x) for x in jax.tree_util.tree_leaves(template)]
    if not isinstance(saved, list) or len(saved) != len(want):
        raise _fail(what, type(saved).__name__, f"a list of {len(want)} arrays")
    for i, (a, b) in enumerate(zip(saved, want, strict=True)):
        if not isinstance(a, np.ndarray) or a.shape != b.shape or a.dtype != b.dtype:
            shown = (getattr(a, "shape", None), getattr(a, "dtype", None))
            raise _fail(f"{what}[{i}]", shown, f"shape {b.shape} of {b.dtype}")


def _finite(value: Any) -> bool:
    number = isinstance(value, int | float | np.integer | np.floating)
    return number and not isinstance(value, bool) and abs(float(value)) < _HUGE


def _numbers(value: Any, what: str) -> None:
    if not isinstance(value, list) or not all(map(_finite, value)):
        raise _fail(what, value, "a list of finite numbers")


def _optional_dict(value: Any, what: str) -> None:
    if value is not None and not isinstance(value, dict):
        raise _fail(what, value, "an object or null")


def _record(r: DesignRecord, i: int) -> None:
    """One finished design's record, every field of the type the loop writes."""
    what = f"design record {i}"
    _count(r.design_id, f"{what} id")
    _count(r.episodes, f"{what} episodes")
    _numbers(r.design, f"{what} design")
    _numbers(r.env_returns, f"{what} env_returns")
    for name in ("score", "wall_time"):
        if not _finite(getattr(r, name)):
            raise _fail(f"{what} {name}", getattr(r, name), "a finite number")
    if not isinstance(r.phase, str):
        raise _fail(f"{what} phase", r.phase, "a string")
    _optional_dict(r.optimiser, f"{what} optimiser")
    _optional_dict(r.surrogate, f"{what} surrogate")


def _records(state: dict[str, Any]) -> None:
    progress = state["progress"]
    try:
        p = Progress(**progress)
        records = [DesignRecord(**d) for d in state["designs"]]
    except TypeError as exc:
        raise ValueError(
            f"its progress or design records do not fit this version ({exc})"
        ) from None
    for name in ("design_id", "design_episode", "episode"):
        _count(getattr(p, name), f"progress.{name}")
    if not isinstance(p.phase, str) or not isinstance(p.design_returns, list):
        raise _fail("progress", progress, "phase a string and design_returns a list")
    _numbers(p.design_returns, "progress.design_returns")
    _optional_dict(p.optimiser, "progress.optimiser")
    _optional_dict(p.surrogate, "progress.surrogate")
    if not isinstance(p.opened, bool) or not isinstance(p.done, bool):
        raise _fail("progress", progress, "opened and done true or false")
    for i, r in enumerate(records):
        _record(r, i)
    diagnostics = state.get("design_diagnostics", {})
    if not isinstance(diagnostics, dict) or not all(
        isinstance(k, str) and (v is None or _finite(v)) for k, v in diagnostics.items()
    ):
        raise _fail("design_diagnostics", diagnostics, "an object of numbers or nulls")
    for i, pair in enumerate(state["recent"]):
        if not _finite(pair[1]) or np.ndim(_array(pair[0], f"recent[{i}] features")) != 2:
            raise _fail(f"recent[{i}]", pair, "a pair of (steps, features) numbers and a return")
    _demos(state["demos"])
    for name in ("rng", "env_rng", "design_rng"):
        if name == "design_rng" and state.get(name) is None:  # cosil 0.6: one stream
            continue
        try:
            generator = generator_from_state(state[name])
        except (TypeError, ValueError, KeyError, OverflowError) as exc:
            raise _fail(name, state[name], f"a numpy generator state ({exc})") from None
        if not isinstance(generator.bit_generator, np.random.PCG64):  # what the run restores
            raise _fail(name, state[name]["bit_generator"], "a PCG64 state")


def _demos(demos: Any) -> None:
    if demos is None:
        return
    if not isinstance(demos, dict) or not isinstance(demos.get("episodes"), list):
        raise _fail("demos", demos, "null or an object of episodes and returns")
    returns = demos.get("returns")
    returns = returns.tolist() if isinstance(returns, np.ndarray) else returns
    _numbers(returns, "demos returns")
    if len(returns) != len(demos["episodes"]) or not demos["episodes"]:
        raise _fail("demos", f"{len(demos['episodes'])} episodes", "one return per episode")
    for i, e in enumerate(demos["episodes"]):
        if _array(e, f"demos episode {i}").ndim != 2 or len(e) < 2 or not np.isfinite(e).all():
            raise _fail(f"demos episode {i}", e.shape, "(steps >= 2, features) finite numbers")


def _against_run_counts(state: dict[str, Any], run: CoDesignRun) -> None:
    """Counts and widths that must agree with the run (its design width, features, D's size,
    how many episodes and designs it can have)."""
    p, width = state["progress"], run.design_dim
    schedule = run.config.schedule
    if p["design_id"] > run.total_designs or p["episode"] > run.total_designs * max(
        schedule.episodes_per_design, 1
    ):
        raise _fail("progress", p, f"at most {run.total_designs} designs of this run")
    if len(state["start_obs"]) != p["episode"]:
        raise _fail("start_obs", np.shape(state["start_obs"]), f"{p['episode']} rows")
    for i, d in enumerate(state["designs"]):
        if len(d["design"]) != width:
            raise _fail(f"design record {i} design", d["design"], f"{width} numbers")
    for i, (features, _) in enumerate(state["recent"]):
        if np.shape(features)[1] != run.feat_dim:
            raise _fail(f"recent[{i}] features", np.shape(features), f"{run.feat_dim} columns")
    demos = state["demos"]
    if demos is not None:
        want = run.config.imitation.demos
        if len(demos["episodes"]) != want:
            raise _fail("demos", f"{len(demos['episodes'])} episodes", f"{want} (demos)")
        for i, e in enumerate(demos["episodes"]):
            if e.shape[1] != run.feat_dim:
                raise _fail(f"demos episode {i}", e.shape, f"{run.feat_dim} features a step")


def _against_run(state: dict[str, Any], run: CoDesignRun) -> None:
    _leaves_like(state["population"], run.population, "population")
    _leaves_like(state["individual"], run.individual.agent, "individual agent")
    if state["sail"] is not None and run.individual.sail is not None:
        _leaves_like(state["sail"], run.individual.sail, "SAIL state")
    design = _array(state["design"], "design")
    if design.shape != np.shape(run.design) or not np.isfinite(design).all():
        raise _fail("design", design, f"{np.shape(run.design)} finite numbers")
    key = np.asarray(run.key)
    if _array(state["key"], "key").shape != key.shape or state["key"].dtype != key.dtype:
        shown = (state["key"].shape, str(state["key"].dtype))
        raise _fail("key", shown, f"shape {key.shape} of {key.dtype}")
    _against_run_counts(state, run)
    want = run.C.rows(0, 0)
    current = state["current"]
    if not isinstance(current, dict) or set(current) != set(want):
        raise _fail("current-design buffer", current, f"the fields {sorted(want)}")
    lengths = {len(_array(a, f"current[{k}]")) for k, a in current.items()}
    for k, a in current.items():
        if a.shape[1:] != want[k].shape[1:] or len(lengths) != 1:
            raise _fail(f"current[{k}]", a.shape, f"rows of shape {want[k].shape[1:]}")
    start = _array(state["start_obs"], "start_obs")
    if start.shape[1:] != run.start_obs.shape[1:] or len(start) > len(run.start_obs):
        raise _fail("start_obs", start.shape, f"rows of shape {run.start_obs.shape[1:]}")


def check_counts(meta: dict[str, Any], names: tuple[str, ...]) -> None:
    """A ``ValueError`` unless each of ``names`` present in ``meta`` is a sensible count."""
    for name in names:
        if name in meta:
            _count(meta[name], f"record's {name}")


def check_state(state: Any, run: CoDesignRun | None = None, agent: Any = None) -> None:
    """A ``ValueError`` saying what is off if ``state`` is not a run state this code writes
    (``run_state``), or, given ``run``, not one that ``run`` can be restored from; ``agent``:
    the plain-SAC agent whose networks a shared bootstrap's population and individual hold."""
    if not isinstance(state, dict):
        raise _fail("state", type(state).__name__, "a dict")
    missing = [k for k in _KEYS if k not in state]
    if missing:
        raise ValueError(f"its state lacks {missing}")
    online = state["online"]
    if not isinstance(online, list) or len(online) != 3:
        raise _fail("online counters", online, "a list of 3 integers")
    for value in (*online, state["p_rows"], state["demo_replacements"]):
        _count(value, "counter")
    if not isinstance(state["progress"], dict) or not isinstance(state["designs"], list):
        raise _fail("progress", type(state["progress"]).__name__, "a dict and a list of designs")
    if not isinstance(state["recent"], list) or any(
        not isinstance(r, list) or len(r) != 2 for r in state["recent"]
    ):
        raise _fail("recent", state["recent"], "a list of pairs")
    _records(state)
    if run is not None:
        _against_run(state, run)
    if agent is not None:
        _leaves_like(state["population"], agent, "population")
        _leaves_like(state["individual"], agent, "individual agent")
