"""``cosil report`` and ``cosil video``: the pictures researchers judge co-design by.

``build_report(dirs, out)`` reads run directories (or sweep directories holding them), groups
them by robot and method and writes into ``out``:

==============================  ==================================================================
``<task>-sorted.png``           Fig. 1: design scores sorted worst to best, mean +- std over seeds
``<task>-order.png``            Fig. 4: design scores in the order met, against episodes
``<task>-design-params.png``    Fig. 5: each design parameter over the run, bounds dashed
``<task>-returns.png``          episode return against episodes, design changes marked
``<task>-<method>-strip.png``   Figs. 8-10: the designs one run evolved, rendered at one scale
``<task>-<method>-best.mp4``    the best design's policy walking (``.gif`` if MP4 fails)
``report.json``                 every plotted number, the table and the notes
``index.html``                  all of the above, offline-readable, images beside it
==============================  ==================================================================

``<task>`` is the robot, or ``robot-E<episodes_per_design>-T<max_episode_steps>`` when runs of
one robot differ in those (the paper's Humanoid-300 and Humanoid-1000 are separate tasks).

Scores are recomputed from ``metrics.csv`` with :func:`cosil.coadapt.score.design_score`
(the run's ``score_top_fraction``) for every design that has a ``designs.jsonl`` record, i.e.
every finished design; a design still being trained is left out. A figure that cannot be made
(no GL for rendering, no policy loader, no checkpoint) is replaced by a note saying why, and the
rest of the report is still written. Only the files named above are (over)written in ``out``.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import html
import json
import math
import re
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cosil.analysis import plots
from cosil.coadapt.score import design_score
from cosil.runs.atomic import atomic_write_text

__all__ = [
    "DesignRecord",
    "Report",
    "RunData",
    "Task",
    "build_report",
    "discover_runs",
    "group_runs",
    "load_run",
    "resolve_design",
]

PolicyLoader = Callable[[Path, int], Callable[[np.ndarray], np.ndarray]]
_MAX_DEPTH = 4  # how deep a sweep directory is searched for run directories


# ------------------------------------------------------------------------------ reading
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

    @property
    def robot(self) -> str:
        return str(self.config["robot"])

    @property
    def method(self) -> str:
        return str(self.config["method"])

    @property
    def seed(self) -> int | None:
        return self.config.get("seed")

    @property
    def top_fraction(self) -> float:
        return float(self.config.get("score_top_fraction", 0.2))

    @property
    def n_episodes(self) -> int:
        return int(self.episode.size)

    def elapsed(self, until: float | None = None) -> float | None:
        """Seconds from the run's start to ``until`` (default: its last episode)."""
        if self.wall_time.size == 0:
            return None
        first = float(self.wall_time.min())
        # meta.json's start precedes the first episode; a clock that disagrees is not trusted.
        start = (
            self.start_time if self.start_time is not None and self.start_time <= first else first
        )
        end = float(self.wall_time.max()) if until is None else until
        return max(0.0, end - start)


def is_run_dir(path: Path) -> bool:
    return (path / "config.json").is_file() or (path / "metrics.csv").is_file()


def discover_runs(paths: Iterable[str | Path]) -> list[Path]:
    """Run directories named by ``paths``: each a run directory or a directory holding some
    (searched ``_MAX_DEPTH`` levels deep, hidden folders skipped). Raises ``ValueError`` naming
    a path that is neither."""
    found: list[Path] = []
    for raw in paths:
        path = Path(raw)
        if not path.is_dir():
            raise ValueError(
                f"{path} does not exist or is not a directory; expected a run "
                "directory or a directory of run directories"
            )
        runs = [path] if is_run_dir(path) else _search(path, _MAX_DEPTH)
        if not runs:
            raise ValueError(
                f"{path} is not a cosil run directory (no config.json or metrics.csv) and "
                f"contains none (searched {_MAX_DEPTH} levels deep)"
            )
        found.extend(r for r in runs if r.resolve() not in {f.resolve() for f in found})
    return found


def _search(path: Path, depth: int) -> list[Path]:
    if depth == 0:
        return []
    out: list[Path] = []
    for child in sorted(p for p in path.iterdir() if p.is_dir() and not p.name.startswith(".")):
        out.extend([child] if is_run_dir(child) else _search(child, depth - 1))
    return out


def _whole_lines(path: Path) -> list[str]:
    """The file's complete lines: a last line without newline is being written (the run is
    live) or was torn by a crash, and is left out."""
    text = path.read_text(encoding="utf-8")
    lines = text.split("\n")
    return lines[:-1]  # the piece after the last newline is empty or torn


def _read_json(path: Path) -> dict[str, Any]:
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read {path}: {exc}") from exc
    if not isinstance(value, dict):
        raise ValueError(f"{path} holds a {type(value).__name__}; expected a JSON object")
    return value


def _start_time(path: Path) -> float | None:
    try:
        stamp = _read_json(path / "meta.json").get("start_time")
        return _dt.datetime.fromisoformat(stamp).timestamp() if stamp else None
    except (ValueError, TypeError):
        return None


_NEEDED = (
    "design_id",
    "episode",
    "env_return",
    "il_return",
    "episode_length",
    "unstable",
    "wall_time",
)


def _read_metrics(path: Path) -> dict[str, NDArray]:
    columns: dict[str, list[str]] = {k: [] for k in _NEEDED}
    if path.is_file():
        reader = csv.DictReader(_whole_lines(path))
        missing = [k for k in _NEEDED if k not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: header lacks {missing}; expected {list(_NEEDED)}")
        for row in reader:
            for k in _NEEDED:
                columns[k].append(row[k])

    def num(k: str, dtype: Any) -> NDArray:
        try:
            return np.array(
                [float(v) if v != "" else math.nan for v in columns[k]], dtype=float
            ).astype(dtype)
        except ValueError as exc:
            raise ValueError(f"{path}: column {k!r} has a non-number: {exc}") from exc

    return {
        "design_id": num("design_id", np.int64),
        "episode": num("episode", np.int64),
        "env_return": num("env_return", np.float64),
        "il_return": num("il_return", np.float64),
        "episode_length": num("episode_length", np.int64),
        "unstable": num("unstable", np.float64) > 0,
        "wall_time": num("wall_time", np.float64),
    }


def load_run(path: str | Path) -> RunData:
    """Read one run directory. Raises ``ValueError`` naming the file and field for bad input."""
    path = Path(path)
    config = _read_json(path / "config.json")
    for key in ("robot", "method"):
        if not isinstance(config.get(key), str):
            raise ValueError(
                f"{path / 'config.json'}: field {key!r} = {config.get(key)!r}; expected a string"
            )
    try:
        status = (path / "status").read_text(encoding="utf-8").split("\n", 1)[0].strip() or None
    except FileNotFoundError:
        status = None
    cols = _read_metrics(path / "metrics.csv")
    records = []
    designs_path = path / "designs.jsonl"
    if designs_path.is_file():
        for n, line in enumerate(_whole_lines(designs_path), 1):
            if line.strip():
                try:
                    records.append(json.loads(line))
                except json.JSONDecodeError as exc:
                    raise ValueError(f"{designs_path} line {n}: not JSON ({exc})") from exc
    top = float(config.get("score_top_fraction", 0.2))
    notes: list[str] = []
    designs: list[DesignRecord] = []
    cum = 0
    for rec in sorted(records, key=lambda r: int(r["design_id"])):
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
            continue
        cum = end
        designs.append(
            DesignRecord(
                design_id=did,
                design=tuple(float(v) for v in rec["design"]),
                score=float(score),
                logged_score=None if logged is None else float(logged),
                episodes=n_ep,
                end_episode=end,
                phase=rec.get("phase"),
                wall_time=rec.get("wall_time"),
            )
        )
    if not designs:
        notes.append("no finished designs yet")
    return RunData(
        path=path,
        config=config,
        status=status,
        designs=tuple(designs),
        start_time=_start_time(path),
        notes=tuple(notes),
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
    """Group by robot and, where runs of a robot differ, episodes per design and steps."""
    by_robot: dict[str, list[RunData]] = {}
    for r in runs:
        by_robot.setdefault(r.robot, []).append(r)
    tasks = []
    for robot in sorted(by_robot):

        def schedule(r: RunData) -> tuple[Any, Any]:
            return r.config.get("episodes_per_design"), r.config.get("max_episode_steps")

        schedules = sorted({schedule(r) for r in by_robot[robot]}, key=str)
        for sched in schedules:
            label = robot if len(schedules) == 1 else f"{robot}-E{sched[0]}-T{sched[1]}"
            members = [r for r in by_robot[robot] if schedule(r) == sched]
            by_method: dict[str, list[RunData]] = {}
            for r in sorted(members, key=lambda r: (str(r.seed), str(r.path))):
                by_method.setdefault(r.method, []).append(r)
            tasks.append(Task(label, robot, by_method))
    return tasks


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


# ------------------------------------------------------------------------------ building
@dataclasses.dataclass
class Report:
    """What ``build_report`` wrote: the index, every file, the data and the notes."""

    out: Path
    index: Path
    files: list[Path]
    data: dict[str, Any]
    notes: list[str]


def _robot_space(robot: str) -> tuple[list[str] | None, tuple | None, list[float] | None, str]:
    """Design names, bounds and stock design of a registered robot, or a note why not."""
    try:
        import cosil.envs

        env = cosil.envs.make(robot).unwrapped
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
    from cosil.runs.policy_io import load_policy  # lazy: written alongside this module

    return lambda run_dir, design_id: load_policy(run_dir, design_id)


def _best(runs: Sequence[RunData]) -> tuple[RunData, DesignRecord] | None:
    best = [(r, resolve_design(r, "best")) for r in runs if r.designs]
    return max(best, key=lambda rd: rd[1].score) if best else None


def _fmt_seconds(s: float | None) -> str:
    if s is None:
        return "?"
    s = int(round(s))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _table(task: Task, names: Sequence[str] | None) -> list[dict[str, Any]]:
    rows = []
    for method in plots.ordered_methods(list(task.runs_by_method)):
        runs = task.runs_by_method[method]
        found = _best(runs)
        if found is None:
            continue
        run, d = found
        per_seed = [resolve_design(r, "best").score for r in runs if r.designs]
        labels = (
            names
            if names is not None and len(names) == len(d.design)
            else [f"xi[{i}]" for i in range(len(d.design))]
        )
        rows.append(
            {
                "method": method,
                "color": plots.method_color(method),
                "seeds": [r.seed for r in runs],
                "best_score": d.score,
                "best_per_seed_mean": float(np.mean(per_seed)),
                "best_per_seed_std": float(np.std(per_seed)),
                "seed": run.seed,
                "run": str(run.path),
                "design_id": d.design_id,
                "design": dict(zip(labels, d.design, strict=True)),
                "episodes_to_best": d.end_episode,
                "episodes_total": run.n_episodes,
                "wall_time_to_best": run.elapsed(d.wall_time) if d.wall_time else None,
                "wall_time_total": run.elapsed(),
            }
        )
    return rows


def build_report(
    dirs: Sequence[str | Path],
    out: str | Path,
    *,
    include_bootstrap: bool = True,
    strips: bool = True,
    videos: bool = True,
    max_strip_designs: int = 10,
    tile: tuple[int, int] = (320, 240),
    video_steps: int | None = None,
    video_size: tuple[int, int] = (320, 240),
    policy_loader: PolicyLoader | None = None,
) -> Report:
    """Read ``dirs`` (run or sweep directories) and write the report into ``out``.

    ``policy_loader(run_dir, design_id) -> policy`` defaults to
    ``cosil.runs.policy_io.load_policy``. Raises ``ValueError`` for bad input before
    writing anything.
    """
    from cosil.envs.base import RenderingUnavailable

    if max_strip_designs < 1:
        raise ValueError(f"max_strip_designs = {max_strip_designs!r}; allowed: >= 1")
    runs = [load_run(p) for p in discover_runs(dirs)]
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    all_notes: list[str] = []
    gl_error: str | None = None  # after one GL failure, skip the other renders (same cause)
    loader_error: str | None = None
    data: dict[str, Any] = {
        "generated": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "runs": [str(r.path) for r in runs],
        "tasks": {},
    }
    for r in runs:
        all_notes.extend(f"{r.path}: {n}" for n in r.notes)
    tasks = group_runs(runs)
    for task in tasks:
        names, bounds, default, space_note = _robot_space(task.robot)
        tdata: dict[str, Any] = {"robot": task.robot, "figures": {}, "notes": [], "items": []}
        if space_note:
            tdata["notes"].append(space_note)
        with_designs = {m: [r for r in rs if r.designs] for m, rs in task.runs_by_method.items()}
        with_designs = {m: rs for m, rs in with_designs.items() if rs}

        def figure(
            kind: str,
            title: str,
            make: Callable[..., dict[str, Any]],
            *args: Any,
            tdata: dict[str, Any] = tdata,
            slug: str = task.slug,
            **kwargs: Any,
        ) -> None:
            """``make(*args, path, **kwargs)`` into ``<slug>-<kind>.png``, or a note why not."""
            path = out / f"{slug}-{kind}.png"
            try:
                tdata["figures"][kind] = make(*args, path, **kwargs)
                files.append(path)
                tdata["items"].append({"kind": "image", "file": path.name, "title": title})
            except RenderingUnavailable:
                raise  # the caller notes it once and skips the other renders
            except Exception as exc:  # noqa: BLE001 - one figure's failure must not stop the rest
                msg = f"{title}: not made ({type(exc).__name__}: {exc})"
                warnings.warn(msg, RuntimeWarning, stacklevel=2)
                tdata["items"].append({"kind": "note", "title": title, "text": msg})
                tdata["notes"].append(msg)

        if not with_designs:
            tdata["notes"].append("no run of this task has a finished design yet")
        else:
            scored = (task.label, with_designs)
            figure(
                "sorted",
                "Fig. 1: design scores sorted worst to best",
                plots.plot_sorted_scores,
                *scored,
                include_bootstrap=include_bootstrap,
            )
            figure(
                "order",
                "Fig. 4: design scores in the order met",
                plots.plot_order_scores,
                *scored,
                include_bootstrap=include_bootstrap,
            )
            figure(
                "design-params",
                "Fig. 5: design parameters over the run",
                plots.plot_design_parameters,
                *scored,
                names=names,
                bounds=bounds,
                default=default,
            )
        with_rows = {m: [r for r in rs if r.n_episodes] for m, rs in task.runs_by_method.items()}
        with_rows = {m: rs for m, rs in with_rows.items() if rs}
        if with_rows:
            figure(
                "returns",
                "Episode return, design changes marked",
                plots.plot_episode_returns,
                task.label,
                with_rows,
            )
        for method in plots.ordered_methods(list(with_designs)):
            found = _best(with_designs[method])
            assert found is not None
            run, best = found
            label = plots.method_label(method)
            # Figs. 8-10: the run holding the method's best design (the paper: a random seed).
            title = f"Designs evolved by {label} (seed {run.seed})"
            if not strips:
                pass
            elif gl_error:
                tdata["items"].append({"kind": "note", "title": title, "text": gl_error})
            else:
                try:
                    figure(
                        f"{method}-strip",
                        title,
                        plots.plot_design_strip,
                        task.robot,
                        run,
                        max_designs=max_strip_designs,
                        tile=tile,
                    )
                except RenderingUnavailable as exc:
                    gl_error = f"rendering unavailable: {exc}"
                    tdata["items"].append({"kind": "note", "title": title, "text": gl_error})
            if not videos:
                continue
            vtitle = f"Best {label} design ({best.design_id}, seed {run.seed}, score "
            vtitle += f"{best.score:.1f}) walking"
            note = gl_error or loader_error
            if note is None:
                try:
                    loader = policy_loader or default_policy_loader()
                except ImportError as exc:
                    loader_error = note = (
                        "video skipped: the policy loader "
                        f"cosil.runs.policy_io is not available ({exc})"
                    )
            if note is None:
                try:
                    policy = loader(run.path, best.design_id)
                    path = plots_video(
                        task, method, run, best, policy, out, video_steps, video_size
                    )
                    files.append(path)
                    tdata["items"].append({"kind": "video", "file": path.name, "title": vtitle})
                    continue
                except RenderingUnavailable as exc:
                    gl_error = note = f"rendering unavailable: {exc}"
                except Exception as exc:  # noqa: BLE001 - e.g. a missing checkpoint
                    note = f"video not made ({type(exc).__name__}: {exc})"
            tdata["items"].append({"kind": "note", "title": vtitle, "text": note})
        tdata["table"] = _table(task, names)
        tdata["runs"] = [_run_row(r) for rs in task.runs_by_method.values() for r in rs]
        data["tasks"][task.label] = tdata
        all_notes.extend(f"{task.label}: {n}" for n in tdata["notes"])
        all_notes.extend(
            f"{task.label}: {it['text']}"
            for it in tdata["items"]
            if it["kind"] == "note" and it["text"] not in tdata["notes"]
        )
    data["notes"] = all_notes
    json_path, index = out / "report.json", out / "index.html"
    atomic_write_text(json_path, json.dumps(data, indent=1, default=_jsonable) + "\n")
    atomic_write_text(index, _html(data, tasks, runs))
    files += [json_path, index]
    return Report(out=out, index=index, files=files, data=data, notes=all_notes)


def plots_video(
    task: Task,
    method: str,
    run: RunData,
    best: DesignRecord,
    policy: Any,
    out: Path,
    steps: int | None,
    size: tuple[int, int],
) -> Path:
    """Record ``policy`` on ``best``'s design into ``<task>-<method>-best.mp4`` (or .gif)."""
    from cosil.analysis.video import record_video

    # Remove a stale clip of the other format so the page never shows an old video.
    target = out / f"{task.slug}-{method}-best.mp4"
    written = record_video(
        task.robot, best.design, policy, target, steps=steps, width=size[0], height=size[1]
    )
    other = target.with_suffix(".gif" if written.suffix == ".mp4" else ".mp4")
    other.unlink(missing_ok=True)
    return written


def _run_row(r: RunData) -> dict[str, Any]:
    return {
        "run": str(r.path),
        "method": r.method,
        "seed": r.seed,
        "status": r.status,
        "preset": r.config.get("preset"),
        "designs": len(r.designs),
        "episodes": r.n_episodes,
        "unstable": int(r.unstable.sum()),
        "wall_time": r.elapsed(),
        "notes": list(r.notes),
    }


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(f"{type(v).__name__} is not JSON-serialisable")


# ------------------------------------------------------------------------------ HTML
_CSS = """
body{font-family:system-ui,sans-serif;margin:1.5em auto;max-width:1100px;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.5em;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:left;vertical-align:top}
th{background:#f3f3f3} figure{margin:1em 0} img,video{max-width:100%;border:1px solid #eee}
figcaption{font-size:.9em;color:#555} .note{background:#fff4e0;border-left:4px solid #f0a030;
padding:.4em .7em} .swatch{display:inline-block;width:.8em;height:.8em;margin-right:.3em}
code{font-size:.9em}
"""


def _e(v: Any) -> str:
    return html.escape(str(v), quote=True)


def _num(v: float | None, fmt: str = ".1f") -> str:
    return "?" if v is None else format(v, fmt)


def _html(data: Mapping[str, Any], tasks: Sequence[Task], runs: Sequence[RunData]) -> str:
    parts = [
        "<!doctype html>\n<html lang='en'><head><meta charset='utf-8'>",
        "<title>cosil report</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>cosil co-design report</h1>",
        f"<p>Generated {_e(data['generated'])} from {len(runs)} run(s). Scores are the mean of "
        "each design's best episode returns (the run's <code>score_top_fraction</code>), "
        "recomputed from <code>metrics.csv</code>; bands are mean &plusmn; std across seeds, "
        "aligned by position and truncated to the shortest seed.</p>",
        "<nav><ul>"
        + "".join(f"<li><a href='#{_e(t.slug)}'>{_e(t.label)}</a></li>" for t in tasks)
        + "</ul></nav>",
    ]
    for task in tasks:
        td = data["tasks"][task.label]
        parts.append(f"<section id='{_e(task.slug)}'><h2>{_e(task.label)}</h2>")
        parts.append("<h3>Best design per method</h3>")
        if td["table"]:
            params = list(td["table"][0]["design"])
            head = [
                "method",
                "seeds",
                "best score",
                "best per seed (mean &plusmn; std)",
                "seed",
                "design",
                *map(_e, params),
                "episodes (to best / total)",
                "wall time (to best / total)",
            ]
            parts.append("<table><tr>" + "".join(f"<th>{h}</th>" for h in head) + "</tr>")
            for row in td["table"]:
                cells = [
                    f"<span class='swatch' style='background:{_e(row['color'])}'></span>"
                    + _e(plots.method_label(row["method"])),
                    _e(len(row["seeds"])),
                    _num(row["best_score"]),
                    f"{_num(row['best_per_seed_mean'])} &plusmn; {_num(row['best_per_seed_std'])}",
                    _e(row["seed"]),
                    _e(row["design_id"]),
                    *(_num(v, ".4g") for v in row["design"].values()),
                    f"{row['episodes_to_best']} / {row['episodes_total']}",
                    f"{_fmt_seconds(row['wall_time_to_best'])} / "
                    f"{_fmt_seconds(row['wall_time_total'])}",
                ]
                parts.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
            parts.append("</table>")
        else:
            parts.append("<p class='note'>No finished designs yet.</p>")
        for note in td["notes"]:
            parts.append(f"<p class='note'>{_e(note)}</p>")
        for it in td["items"]:
            title = _e(it["title"])
            if it["kind"] == "image":
                parts.append(
                    f"<figure><img src='{_e(it['file'])}' alt='{title}'>"
                    f"<figcaption>{title}</figcaption></figure>"
                )
            elif it["kind"] == "video" and it["file"].endswith(".gif"):
                parts.append(
                    f"<figure><img src='{_e(it['file'])}' alt='{title}'>"
                    f"<figcaption>{title} (GIF: MP4 writing failed)</figcaption>"
                    "</figure>"
                )
            elif it["kind"] == "video":
                parts.append(
                    f"<figure><video src='{_e(it['file'])}' controls loop muted "
                    f"autoplay playsinline></video><figcaption>{title} "
                    f"(<a href='{_e(it['file'])}'>MP4</a>)</figcaption></figure>"
                )
            else:
                parts.append(f"<p class='note'><b>{title}</b>: {_e(it['text'])}</p>")
        parts.append(
            "<h3>Runs</h3><table><tr><th>run</th><th>method</th><th>seed</th>"
            "<th>preset</th><th>status</th><th>designs</th><th>episodes</th>"
            "<th>unstable</th><th>wall time</th><th>notes</th></tr>"
        )
        for r in td["runs"]:
            cells = [
                r["run"],
                r["method"],
                r["seed"],
                r["preset"],
                r["status"],
                r["designs"],
                r["episodes"],
                r["unstable"],
                _fmt_seconds(r["wall_time"]),
                "; ".join(r["notes"]),
            ]
            parts.append("<tr>" + "".join(f"<td>{_e(c)}</td>" for c in cells) + "</tr>")
        parts.append("</table></section>")
    parts.append("<p><a href='report.json'>report.json</a>: every plotted number.</p>")
    parts.append("</body></html>\n")
    return "\n".join(parts)
