"""Reading run directories: what ``cosil report`` and ``cosil video`` know about a run.

``load_run`` reads one run directory into a :class:`RunData` (per-episode columns as arrays,
finished designs as :class:`DesignRecord`; :mod:`cosil.analysis.discovery` finds them),
``group_runs`` groups runs into :class:`Task` s and ``resolve_design`` picks a design by name.
A design's score is recomputed from ``metrics.csv`` with
:func:`cosil.coadapt.score.design_score`; a design still being trained (no ``designs.jsonl``
record yet) is left out, and so is a torn last line of a live run's files.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import re
import socket
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cosil.analysis.runfiles import (
    read_design_lines,
    read_diagnostics,
    read_expert,
    read_metrics,
    top_fraction,
)
from cosil.analysis.variants import by_variant
from cosil.coadapt.score import design_score
from cosil.envs.base import PAPER_DESIGN_BOUNDS
from cosil.runs.atomic import describe_os_error
from cosil.runs.files import read_json, read_text
from cosil.runs.writerlock import is_written

__all__ = [
    "DesignRecord",
    "PolicyLoader",
    "RunData",
    "Task",
    "default_policy_loader",
    "group_runs",
    "load_run",
    "resolve_design",
    "design_bounds",
    "robot_space",
]

PolicyLoader = Callable[[Path, int], Callable[[np.ndarray], np.ndarray]]


@dataclasses.dataclass(frozen=True)
class DesignRecord:
    """One finished design of a run (a ``designs.jsonl`` record joined with its episodes)."""

    design_id: int
    design: tuple[float, ...]
    score: float  #: recomputed from metrics.csv; the logged score if it has no rows
    logged_score: float | None
    episodes: int  #: this design's episodes
    end_episode: int  #: episodes run in total when this design finished
    phase: str | None
    wall_time: float | None  #: Unix time when the design finished
    #: Eq. 14's value split into its RL and IL terms (``designs.jsonl``'s ``surrogate``), if logged
    surrogate: dict[str, float] | None = None


@dataclasses.dataclass(frozen=True)
class RunData:
    """Everything the report needs from one run directory (per-episode columns as arrays)."""

    path: Path
    config: dict[str, Any]
    status: str | None
    design_id: NDArray[np.int64]
    episode: NDArray[np.int64]
    env_return: NDArray[np.float64]
    il_return: NDArray[np.float64]  #: NaN where empty (no IL reward, e.g. coadapt)
    episode_length: NDArray[np.int64]
    unstable: NDArray[np.bool_]
    wall_time: NDArray[np.float64]
    designs: tuple[DesignRecord, ...]
    start_time: float | None  #: Unix time the run started (meta.json), if known
    notes: tuple[str, ...] = ()
    #: ``diagnostics.csv``'s columns (NaN = not available), or ``None`` if the run has none
    diagnostics: dict[str, NDArray[np.float64]] | None = None
    expert: dict[str, Any] | None = None  #: ``expert.json``, if the run has one
    #: the method as a report names it, set by :func:`group_runs`: a variant of the method
    #: where runs of it with other settings are reported beside it (``coadapt[omega_opt=0.1]``)
    variant: str | None = None

    @property
    def robot(self) -> str:
        return str(self.config["robot"])

    @property
    def method(self) -> str:
        return str(self.config["method"])

    @property
    def reported_method(self) -> str:
        """The method, or its variant (:mod:`cosil.analysis.variants`), as reported."""
        return self.variant or self.method

    @property
    def seed(self) -> int | None:
        return self.config.get("seed")

    @property
    def top_fraction(self) -> float:
        return float(self.config.get("score_top_fraction", 0.2))

    @property
    def n_episodes(self) -> int:
        return int(self.episode.size)

    def _adopted(self) -> NDArray[np.bool_]:
        """Episodes adopted from a shared bootstrap run (they keep its wall times): the
        bootstrap designs' rows of a run whose config says it shares them; for a config.json
        older than ``share_bootstrap``, the rows older than the run's start."""
        if self.config.get("share_bootstrap") is True and self.config.get("bootstrap_designs"):
            ids = [d.design_id for d in self.designs if d.phase == "bootstrap"]
            return np.isin(self.design_id, ids)
        if self.start_time is None:
            return np.zeros(self.wall_time.shape, bool)
        return self.wall_time < self.start_time

    @property
    def adopted_episodes(self) -> int:
        """Episodes that this run adopted from a shared bootstrap run rather than ran."""
        return int(self._adopted().sum())

    def elapsed(self, until: float | None = None) -> float | None:
        """The run's own seconds, from its start to ``until`` (default: its last episode). Its
        start is meta.json's, or the last adopted episode's if later: a run that trained the
        shared bootstrap on its way (the first of its seed) began its own work after that."""
        if self.wall_time.size == 0:
            return None
        adopted = self._adopted()
        starts = [] if self.start_time is None else [self.start_time]
        if adopted.any():
            starts.append(float(self.wall_time[adopted].max()))
        start = max(starts) if starts else float(self.wall_time.min())
        end = float(self.wall_time.max()) if until is None else until
        return max(0.0, end - start)


def _read_json(path: Path, missing: str = "") -> dict[str, Any]:
    """The JSON object in ``path``; ``missing``: what to add when there is no such file."""
    try:
        value = read_json(path)
    except FileNotFoundError:  # not describe_os_error's "directory does not exist": a write's
        raise ValueError(f"{path}: no such file{missing}") from None
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {describe_os_error(exc)}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{path} holds a {type(value).__name__}; expected a JSON object")
    return value


def _read_meta(path: Path) -> dict[str, Any]:
    """``meta.json`` (optional: ``{}`` when missing or unreadable)."""
    try:
        return _read_json(path / "meta.json")
    except ValueError:
        return {}


def _start_time(meta: dict[str, Any]) -> float | None:
    try:
        stamp = meta.get("start_time")
        return _dt.datetime.fromisoformat(stamp).timestamp() if stamp else None
    except (ValueError, TypeError):
        return None


def _read_status(path: Path, meta: dict[str, Any]) -> str | None:
    """The status word; ``running`` with no process of this machine writing a run this machine
    wrote last (it was killed) reads ``interrupted``."""
    try:
        status = read_text(path / "status").split("\n", 1)[0].strip() or None
    except FileNotFoundError:
        return None
    if status != "running" or _last_writer_host(meta) != socket.gethostname():
        return status  # another machine's run may be live: this one cannot tell
    return "interrupted" if is_written(path) is False else status


def _last_writer_host(meta: dict[str, Any]) -> str | None:
    resumes = meta.get("resumes")
    last = resumes[-1] if isinstance(resumes, list) and resumes else meta
    return last.get("hostname") if isinstance(last, dict) else None


def _join_design(
    rec: Mapping[str, Any], cols: Mapping[str, NDArray], top: float, cum: int, notes: list[str]
) -> DesignRecord | None:
    """``rec`` joined with its episodes (``cum``: episodes before it); notes say what was off."""
    did = int(rec["design_id"])
    mask = cols["design_id"] == did
    logged = rec.get("score")
    if mask.any():
        score = design_score(cols["env_return"][mask], top)
        end = int(cols["episode"][mask].max()) + 1
        n_ep = int(mask.sum())
        if logged is not None and not math.isclose(score, logged, rel_tol=1e-6, abs_tol=1e-6):
            notes.append(
                f"design {did}: logged score {logged:.6g} differs from "
                f"{score:.6g} recomputed from metrics.csv (plotted)"
            )
    elif logged is not None:
        score, n_ep = float(logged), int(rec.get("episodes") or 0)
        end = cum + n_ep
        notes.append(f"design {did}: no episodes in metrics.csv; logged score used")
    else:
        notes.append(f"design {did}: no episodes and no score; left out")
        return None
    return DesignRecord(
        design_id=did,
        design=tuple(float(v) for v in rec["design"]),
        score=float(score),
        logged_score=None if logged is None else float(logged),
        episodes=n_ep,
        end_episode=end,
        phase=rec.get("phase"),
        wall_time=rec.get("wall_time"),
        surrogate=_surrogate(rec.get("surrogate")),
    )


def _surrogate(value: Any) -> dict[str, float] | None:
    """The record's ``surrogate`` object, its number-valued keys only (unknown keys kept)."""
    if not isinstance(value, dict):
        return None
    kept = {
        str(k): float(v)
        for k, v in value.items()
        if isinstance(v, int | float) and not isinstance(v, bool) and abs(v) < 1e300
    }
    return kept or None


_NO_CONFIG = (
    " (a run folder holds config.json, written when the run starts: its robot, method and "
    "settings; restore it from a copy of the run)"
)


def load_run(path: str | Path) -> RunData:
    """Read one run directory. Raises ``ValueError`` naming the file and field for bad input."""
    path = Path(path)
    config = _read_json(path / "config.json", _NO_CONFIG)
    for key in ("robot", "method"):
        if not isinstance(config.get(key), str):
            raise ValueError(
                f"{path / 'config.json'}: field {key!r} = {config.get(key)!r}; expected a string"
            )
    cols = read_metrics(path / "metrics.csv")
    meta = _read_meta(path)
    top = top_fraction(config, path / "config.json")
    notes: list[str] = []
    designs: list[DesignRecord] = []
    records = read_design_lines(path / "designs.jsonl", config["robot"])
    for rec in sorted(records, key=lambda r: int(r["design_id"])):
        cum = designs[-1].end_episode if designs else 0
        design = _join_design(rec, cols, top, cum, notes)
        if design is not None:
            designs.append(design)
    if not designs:
        notes.append("no finished designs yet")
    diagnostics = read_diagnostics(path / "diagnostics.csv", notes)
    expert = read_expert(path / "expert.json", notes)
    return RunData(
        path=path,
        config=config,
        status=_read_status(path, meta),
        designs=tuple(designs),
        start_time=_start_time(meta),
        notes=tuple(notes),
        diagnostics=diagnostics,
        expert=expert,
        **cols,
    )


@dataclasses.dataclass
class Task:
    """Runs of one robot under one schedule, by method (each list sorted by seed)."""

    label: str
    robot: str
    runs_by_method: dict[str, list[RunData]]

    @property
    def slug(self) -> str:
        return re.sub(r"[^A-Za-z0-9_.-]+", "-", self.label).strip("-") or "task"


def group_runs(runs: Sequence[RunData]) -> list[Task]:
    """Group by robot and, where runs of a robot differ, episodes per design, steps and the
    design box (scores of different boxes are different tasks); within a task by method, and
    runs of a method with other settings by variant (:mod:`cosil.analysis.variants`)."""
    by_robot: dict[str, list[RunData]] = {}
    for r in runs:
        by_robot.setdefault(r.robot, []).append(r)
    tasks = []
    for robot in sorted(by_robot):
        schedules = sorted({_schedule(r) for r in by_robot[robot]}, key=str)
        for sched in schedules:
            label = robot if len(schedules) == 1 else f"{robot}-E{sched[0]}-T{sched[1]}"
            if len(schedules) > 1 and sched[2] != str(DEFAULT_BOUNDS):
                label += "-box" + re.sub(r"[^0-9.]+", "-", sched[2]).strip("-")
            members = [r for r in by_robot[robot] if _schedule(r) == sched]
            tasks.append(Task(label, robot, by_variant(members)))
    return tasks


#: the design box of runs whose config.json predates the field (as JSON holds it)
DEFAULT_BOUNDS = list(PAPER_DESIGN_BOUNDS)


def _schedule(r: RunData) -> tuple[Any, Any, str]:
    box = r.config.get("design_bounds", DEFAULT_BOUNDS)
    return r.config.get("episodes_per_design"), r.config.get("max_episode_steps"), str(box)


def design_bounds(task: Task) -> tuple[float, float] | None:
    """The design box (multiples of the stock design) of a task's runs; None where a
    config.json holds no valid box (the plots then show no bounds)."""
    run = next(r for runs in task.runs_by_method.values() for r in runs)
    box = run.config.get("design_bounds", DEFAULT_BOUNDS)
    ok = isinstance(box, list) and len(box) == 2
    ok = ok and all(isinstance(b, int | float) and not isinstance(b, bool) for b in box)
    return (float(box[0]), float(box[1])) if ok else None


def resolve_design(run: RunData, which: str | int) -> DesignRecord:
    """``best`` (highest score, first on ties), ``last`` (latest finished) or a design id."""
    if not run.designs:
        raise ValueError(f"{run.path}: no finished designs (designs.jsonl is empty or missing)")
    if which == "best":
        return max(run.designs, key=lambda d: d.score)
    if which == "last":
        return run.designs[-1]
    try:
        did = int(which)
    except (TypeError, ValueError):
        raise ValueError(f"design = {which!r}; allowed: best, last or a design id") from None
    for d in run.designs:
        if d.design_id == did:
            return d
    raise ValueError(f"design = {did}; {run.path} has designs {[d.design_id for d in run.designs]}")


def robot_space(
    robot: str, design_bounds: tuple[float, float] | None = PAPER_DESIGN_BOUNDS
) -> tuple[list[str] | None, tuple | None, list[float] | None, str]:
    """Design names, bounds (of the box ``design_bounds`` x the stock design) and stock design
    of a registered robot, or a note why not."""
    try:
        import cosil.envs

        if design_bounds is None:
            raise ValueError("config.json holds no valid design_bounds")
        env = cosil.envs.make(robot, design_bounds=design_bounds).unwrapped
        try:
            space = env.design_space
            return (
                list(env.design_names),
                (space.low.tolist(), space.high.tolist()),
                np.asarray(env.default_design).tolist(),
                "",
            )
        finally:
            env.close()
    except Exception as exc:  # noqa: BLE001 - the robot may not be importable here
        return None, None, None, f"design names and bounds unknown ({type(exc).__name__}: {exc})"


def default_policy_loader() -> PolicyLoader:
    """``cosil.runs.policy_io.load_policy``; raises ``ImportError`` where it is unavailable."""
    from cosil.runs.policy_io import load_policy  # lazy: only videos need it (and JAX)

    return lambda run_dir, design_id: load_policy(run_dir, design_id)
