"""``cosil sweep``: a grid of runs (robots x methods x seeds) launched, watched and finished with
one command, on this machine or on a Ray cluster.

Layout of a sweep directory::

    <DIR>/
      <robot>-<method>-seed<N>/   one run directory per grid point (see cosil.runs.rundir)
      sweep.json                  the manifest: grid, every attempt of every run and its outcome
      summary.csv, summary.json   the last summary table (state, best score, wall time per run)
      .cache/                     what runs share (expert demonstrations), computed once
      .sweep/logs/                each job's console output, one file per attempt
      .sweep/lock                 held by the sweep process working on DIR

Rerunning the same command continues the sweep: completed runs are skipped, interrupted ones
resume from their newest checkpoint, failed ones are retried until they have failed
``1 + retries`` times. Before any run starts, :func:`cosil.runs.session.prepare_shared` is
called once per (robot, seed) group, as a job of its own, so the expert of a group is trained
once and the runs find it in ``.cache``. ``cosil report DIR`` reads a sweep directory.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import fcntl
import hashlib
import io
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cosil.coadapt.config import METHODS, CoDesignConfig
from cosil.coadapt.presets import ROBOT_PRESETS, SIZE_PRESETS, make_config
from cosil.runs.atomic import RunDirError, atomic_write_json, atomic_write_text
from cosil.sweep.engines import (
    ENGINES,
    STOP_GRACE_S,
    Job,
    Outcome,
    make_engine,
    run_dir_state,
)

__all__ = [
    "SweepRun",
    "SweepSpec",
    "parse_seeds",
    "plan_runs",
    "run_sweep",
    "summary_rows",
]

MANIFEST = "sweep.json"
SUMMARY_FIELDS = (
    "run",
    "robot",
    "method",
    "seed",
    "state",
    "attempts",
    "failures",
    "best_score",
    "designs_done",
    "designs_total",
    "wall_time_s",
    "detail",
)


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _cores() -> int:
    return len(os.sched_getaffinity(0))


# ------------------------------------------------------------------------------ grid
def parse_seeds(tokens: Sequence[str | int]) -> list[int]:
    """``["0-3"]`` -> [0, 1, 2, 3]; ``["0", "2", "5-6"]`` or ``["0,2"]`` also work."""
    seeds: list[int] = []
    for token in tokens:
        for part in str(token).split(","):
            part = part.strip()
            if not part:
                continue
            try:
                if "-" in part[1:]:
                    lo, hi = (int(v) for v in part.split("-", 1))
                    if hi < lo:
                        raise ValueError
                    values = range(lo, hi + 1)
                else:
                    values = range(int(part), int(part) + 1)
            except ValueError:
                raise ValueError(
                    f"seeds: {part!r} is not allowed; give integers >= 0 or ranges like 0-3"
                ) from None
            for s in values:
                if s < 0:
                    raise ValueError(f"seeds: {s} is not allowed; seeds are integers >= 0")
                if s not in seeds:
                    seeds.append(s)
    if not seeds:
        raise ValueError("seeds: none given; e.g. --seeds 0-3 or --seeds 0 1 2")
    return seeds


def _unique(values: Sequence[str], field: str, allowed: Sequence[str]) -> list[str]:
    if not values:
        raise ValueError(f"{field}: none given; choose from {list(allowed)}")
    for v in values:
        if v not in allowed:
            raise ValueError(f"{field}: {v!r} is not allowed; choose from {list(allowed)}")
    return list(dict.fromkeys(values))


@dataclasses.dataclass
class SweepSpec:
    """A sweep: the grid, where it lives, and how it is executed. Validated on creation."""

    robots: list[str]
    methods: list[str]
    seeds: list[int]
    out: Path
    preset: str = "paper"
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)
    engine: str = "local"
    address: str | None = None
    parallel: int | None = None  #: local: workers (default cores / cpus); ray: jobs in flight
    cpus_per_run: int | None = None  #: local default: cores / parallel; ray default: 1
    gpus_per_run: float = 0.0
    retries: int = 2  #: a run that has failed 1 + retries times is not started again

    def __post_init__(self) -> None:
        self.robots = _unique(self.robots, "robots", sorted(ROBOT_PRESETS))
        self.methods = _unique(self.methods, "methods", METHODS)
        self.seeds = parse_seeds(self.seeds)
        self.out = Path(self.out).resolve()  # absolute: jobs may run on other nodes
        self.overrides = dict(self.overrides)
        if self.preset not in SIZE_PRESETS:
            raise ValueError(
                f"preset: {self.preset!r} is not allowed; choose from {list(SIZE_PRESETS)}"
            )
        if self.engine not in ENGINES:
            raise ValueError(f"engine: {self.engine!r} is not allowed; choose from {list(ENGINES)}")
        if self.address and self.engine != "ray":
            raise ValueError(f"address: {self.address!r} is only allowed with engine ray")
        for name in ("parallel", "cpus_per_run"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name}: {value!r} is not allowed; it must be >= 1")
        if self.gpus_per_run < 0:
            raise ValueError(f"gpus_per_run: {self.gpus_per_run!r} is not allowed; it must be >= 0")
        if self.retries < 0:
            raise ValueError(f"retries: {self.retries!r} is not allowed; it must be >= 0")
        unknown = {"robot", "method", "seed", "preset"} & set(self.overrides)
        if unknown:
            raise ValueError(f"overrides: {sorted(unknown)} are set by the grid, not overrides")

    @property
    def cache_dir(self) -> str:
        given = self.overrides.get("cache_dir")
        return str(Path(given).resolve() if given else self.out / ".cache")

    def resources(self) -> tuple[int | None, int]:
        """(parallel, cpus per run) after defaults: workers never exceed the cores."""
        cores = _cores()
        if self.engine == "ray":
            return self.parallel, self.cpus_per_run or 1
        if self.parallel is None and self.cpus_per_run is None:
            return cores, 1
        if self.cpus_per_run is None:
            return self.parallel, max(1, cores // self.parallel)
        if self.parallel is None:
            return max(1, cores // self.cpus_per_run), self.cpus_per_run
        return self.parallel, self.cpus_per_run

    def grid(self) -> dict[str, Any]:
        return {
            "robots": self.robots,
            "methods": self.methods,
            "seeds": self.seeds,
            "preset": self.preset,
            "overrides": _jsonable(self.overrides),
        }


def _jsonable(v: Any) -> Any:
    return json.loads(json.dumps(v, default=list))


@dataclasses.dataclass(frozen=True)
class SweepRun:
    """One grid point: its name, run directory and full config."""

    robot: str
    method: str
    seed: int
    name: str
    path: Path
    config: CoDesignConfig

    @property
    def group(self) -> str:
        """Runs of one group share what ``prepare_shared`` computes (same robot and seed)."""
        return f"{self.robot}-seed{self.seed}"

    @property
    def total_designs(self) -> int:
        return self.config.bootstrap_designs + self.config.designs

    @property
    def total_episodes(self) -> int:
        return self.total_designs * self.config.episodes_per_design


def run_name(robot: str, method: str, seed: int) -> str:
    return f"{robot}-{method}-seed{seed}"


def _digest(config: CoDesignConfig) -> str:
    text = json.dumps(_jsonable(config.to_dict()), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def plan_runs(spec: SweepSpec) -> list[SweepRun]:
    """Every grid point's config (all validated here, before any work); robot-major order.

    Raises ``ValueError`` if an existing run directory holds another config than the sweep's
    (a changed preset or override), or holds files but is no run directory.
    """
    runs = []
    for robot in spec.robots:
        for method in spec.methods:
            for seed in spec.seeds:
                overrides = {**spec.overrides, "cache_dir": spec.cache_dir}
                config = make_config(robot, method, spec.preset, seed, **overrides)
                name = run_name(robot, method, seed)
                runs.append(SweepRun(robot, method, seed, name, spec.out / name, config))
    for run in runs:
        _check_existing(run)
    return runs


def _check_existing(run: SweepRun) -> None:
    state = run_dir_state(run.path)
    if state == "foreign":
        raise ValueError(
            f"run {run.name}: {run.path} holds files but no config.json, so it is no cosil run; "
            "move it away or choose another --out"
        )
    config_path = run.path / "config.json"
    if state == "new" or not config_path.is_file():
        return
    stored = json.loads(config_path.read_text(encoding="utf-8"))
    wanted = _jsonable(run.config.to_dict())
    differ = sorted(
        k for k in set(stored) | set(wanted) if k != "cache_dir" and stored.get(k) != wanted.get(k)
    )
    if differ:
        detail = ", ".join(f"{k}: stored {stored.get(k)!r}, now {wanted.get(k)!r}" for k in differ)
        raise ValueError(
            f"run {run.name}: {config_path} differs from this sweep's config ({detail}); rerun "
            "with the same preset and overrides, or choose another --out"
        )


# -------------------------------------------------------------------------- manifest
class Manifest:
    """``sweep.json``: every attempt of every job, rewritten atomically after each event."""

    def __init__(self, path: Path) -> None:
        self.path = path
        if path.is_file():
            self.data = json.loads(path.read_text(encoding="utf-8"))
        else:
            self.data = {"version": 1, "invocations": [], "runs": {}, "prepare": {}}

    def save(self) -> None:
        atomic_write_json(self.path, self.data)

    def entry(self, kind: str, name: str, **fields: Any) -> dict[str, Any]:
        table = self.data["runs" if kind == "run" else "prepare"]
        e = table.setdefault(name, {"attempts": []})
        e.update(fields)
        return e

    def attempts(self, kind: str, name: str) -> list[dict[str, Any]]:
        return self.entry(kind, name)["attempts"]

    def failures(self, name: str) -> int:
        return sum(a.get("outcome") == "failed" for a in self.attempts("run", name))

    def close_orphans(self, out: Path) -> int:
        """Close the attempts a killed sweep process left open: ``completed`` if the run got
        there, else ``interrupted``; the wall time is estimated from the run's last write."""
        n = 0
        for kind, table in (("run", self.data["runs"]), ("prepare", self.data["prepare"])):
            for name, e in table.items():
                for a in e["attempts"]:
                    if a.get("outcome") is not None:
                        continue
                    path = out / name
                    done = kind == "run" and _status(path) == "completed"
                    a["outcome"] = "completed" if done else "interrupted"
                    a["detail"] = "the sweep process died during this attempt"
                    last = _last_write(path if kind == "run" else Path(a.get("log", "")))
                    start = _dt.datetime.fromisoformat(a["start"]).timestamp()
                    if last is not None and last >= start:
                        a["wall_time"] = round(last - start, 2)
                    n += 1
        return n


def _last_write(path: Path) -> float | None:
    """Newest modification time of a run directory's logs (or of a file), if any."""
    names = ("status", "metrics.csv", "designs.jsonl", "log.txt")
    files = [path / n for n in names] if path.is_dir() else [path]
    times = [f.stat().st_mtime for f in files if f.is_file()]
    return max(times) if times else None


# ----------------------------------------------------------------------------- state
def _designs(run_dir: Path) -> list[dict[str, Any]]:
    path = run_dir / "designs.jsonl"
    if not path.is_file():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").split("\n")[:-1]:  # a torn last line: left out
        if line.strip():
            out.append(json.loads(line))
    return out


def _episodes_done(run_dir: Path) -> int:
    try:
        return max(0, (run_dir / "metrics.csv").read_bytes().count(b"\n") - 1)
    except FileNotFoundError:
        return 0


def _status(run_dir: Path) -> str | None:
    try:
        return (run_dir / "status").read_text(encoding="utf-8").split("\n", 1)[0].strip()
    except FileNotFoundError:
        return None


def summary_rows(
    runs: Sequence[SweepRun],
    manifest: Manifest,
    retries: int,
    live: dict[str, str] | None = None,
    blocked: dict[str, str] | None = None,
) -> list[dict[str, Any]]:
    """One row per run: state (completed, running, failed, interrupted, blocked, pending),
    attempts, best score, designs done and wall time summed over attempts."""
    rows = []
    for run in runs:
        attempts = manifest.attempts("run", run.name)
        failures = manifest.failures(run.name)
        designs = _designs(run.path)
        scores = [d["score"] for d in designs if d.get("score") is not None]
        status = _status(run.path)
        detail = ""
        if live and run.name in live:
            state = "running"
            detail = live[run.name]
        elif status == "completed":
            state = "completed"
        elif blocked and run.name in blocked:
            state, detail = "blocked", blocked[run.name]
        elif attempts and attempts[-1].get("outcome") == "failed":
            state = "failed"
            detail = attempts[-1].get("detail", "")
            if failures > retries:
                detail = f"gave up after {failures} failures; {detail}".rstrip("; ")
        elif attempts or status is not None:
            state = "interrupted"
        else:
            state = "pending"
        walls = [a["wall_time"] for a in attempts if a.get("wall_time") is not None]
        rows.append(
            {
                "run": run.name,
                "robot": run.robot,
                "method": run.method,
                "seed": run.seed,
                "state": state,
                "attempts": len(attempts),
                "failures": failures,
                "best_score": max(scores) if scores else None,
                "designs_done": len(designs),
                "designs_total": run.total_designs,
                "wall_time_s": round(sum(walls), 1) if walls else None,
                "detail": detail,
            }
        )
    return rows


def _fmt_time(s: float | None) -> str:
    from cosil.runs.progress import format_duration

    return format_duration(s)


def render_table(rows: Sequence[dict[str, Any]], title: str) -> Any:
    """The summary as a rich Table."""
    from rich.table import Table

    colours = {"completed": "green", "running": "cyan", "failed": "red", "blocked": "red"}
    table = Table(title=title, title_justify="left")
    for col, justify in (
        ("run", "left"),
        ("state", "left"),
        ("attempts", "right"),
        ("best score", "right"),
        ("designs", "right"),
        ("wall time", "right"),
        ("detail", "left"),
    ):
        table.add_column(col, justify=justify)  # type: ignore[arg-type]
    for r in rows:
        colour = colours.get(r["state"], "yellow")
        table.add_row(
            r["run"],
            f"[{colour}]{r['state']}[/{colour}]",
            str(r["attempts"]),
            "-" if r["best_score"] is None else f"{r['best_score']:.2f}",
            f"{r['designs_done']}/{r['designs_total']}",
            _fmt_time(r["wall_time_s"]),
            r["detail"],
        )
    return table


def write_summary(out: Path, rows: Sequence[dict[str, Any]]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=SUMMARY_FIELDS, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: "" if r[k] is None else r[k] for k in SUMMARY_FIELDS})
    atomic_write_text(out / "summary.csv", buf.getvalue())
    atomic_write_json(out / "summary.json", {"generated": _now(), "runs": list(rows)})


# ---------------------------------------------------------------------------- running
@dataclasses.dataclass
class SweepResult:
    """What ``run_sweep`` ended with: the summary rows and whether it was stopped."""

    rows: list[dict[str, Any]]
    stopped: bool = False

    @property
    def ok(self) -> bool:
        return not self.stopped and all(r["state"] == "completed" for r in self.rows)


class _Lock:
    """An exclusive ``flock`` on ``<DIR>/.sweep/lock``: one sweep process per directory."""

    def __init__(self, out: Path) -> None:
        self.path = out / ".sweep" / "lock"
        self.fd: int | None = None

    def __enter__(self) -> _Lock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 200).decode(errors="replace").strip()
            os.close(fd)
            raise RunDirError(
                f"another sweep is working on {self.path.parent.parent} ({holder or 'unknown'}); "
                "wait for it or stop it first",
                self.path,
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {os.uname().nodename}\n".encode())
        self.fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self.fd is not None:
            os.close(self.fd)


class _Sweep:
    """The scheduler: prepare jobs first, then runs as their group is ready, with retries."""

    def __init__(self, spec: SweepSpec, runs: list[SweepRun], console: Any, live: bool) -> None:
        self.spec = spec
        self.runs = runs
        self.console = console
        self.live_display = live
        self.out = spec.out
        self.manifest = Manifest(self.out / MANIFEST)
        self.parallel, self.cpus = spec.resources()
        self.running: dict[str, str] = {}  # run name -> progress text, for the live table
        self.blocked: dict[str, str] = {}
        self.prep_tries: dict[str, int] = {}
        self.unprepared: set[str] = set()  # groups whose runs must wait

    def say(self, message: str) -> None:
        self.console.print(f"[dim]{time.strftime('%H:%M:%S')}[/dim] {message}", highlight=False)

    # -- what to do -------------------------------------------------------------------
    def pending_runs(self) -> list[SweepRun]:
        todo = []
        for run in self.runs:
            if _status(run.path) == "completed":
                continue
            if self.manifest.failures(run.name) > self.spec.retries:
                continue  # given up: reported as failed
            todo.append(run)
        return todo

    def prepare_jobs(self, todo: Sequence[SweepRun]) -> dict[str, list[CoDesignConfig]]:
        """Groups whose shared data is not known to be ready, with their distinct configs."""
        groups: dict[str, dict[str, CoDesignConfig]] = {}
        for run in todo:
            groups.setdefault(run.group, {})[_digest(run.config)] = run.config
        need = {}
        for group, configs in groups.items():
            done = self.manifest.entry("prepare", group).get("done") or {}
            fresh = set(configs) <= set(done.get("digests", [])) and all(
                Path(p).exists() for p in done.get("paths", [])
            )
            if not fresh:
                need[group] = list(configs.values())
        return need

    def job(self, kind: str, name: str, payload: dict[str, Any]) -> Job:
        attempt = len(self.manifest.attempts(kind, name)) + 1
        stem = f"{name}.{attempt}" if kind == "run" else f"prepare-{name}.{attempt}"
        return Job(
            kind=kind,
            name=name,
            attempt=attempt,
            payload=payload,
            log_path=str(self.out / ".sweep" / "logs" / f"{stem}.log"),
            result_path=str(self.out / ".sweep" / "results" / f"{stem}.json"),
            cpus=self.cpus,
            gpus=self.spec.gpus_per_run,
        )

    # -- the loop ---------------------------------------------------------------------
    def execute(self) -> SweepResult:

        # The engine first: a missing Ray or an unreachable cluster fails before any record.
        engine = make_engine(self.spec.engine, self.parallel, self.spec.address, _cores())
        try:
            return self._execute(engine)
        finally:
            engine.close()

    def _execute(self, engine: Any) -> SweepResult:
        from cosil.runs.signals import GracefulStop

        m = self.manifest
        orphans = m.close_orphans(self.out)
        if orphans:
            self.say(f"closed {orphans} attempt(s) left open by a sweep process that died")
        m.data["grid"] = self.spec.grid()
        m.data["invocations"].append(
            {
                "start": _now(),
                "argv": list(sys.argv),
                "engine": self.spec.engine,
                "pid": os.getpid(),
            }
        )
        for run in self.runs:
            m.entry("run", run.name, robot=run.robot, method=run.method, seed=run.seed)
        m.save()

        # Seed-major: the first results compare every robot and method, and runs in flight
        # together differ in robot or method, so they rarely compile the same XLA programs at
        # once (with JAX's persistent compilation cache, later runs load them instead).
        spec = self.spec
        todo = sorted(
            self.pending_runs(),
            key=lambda r: (
                spec.seeds.index(r.seed),
                spec.robots.index(r.robot),
                spec.methods.index(r.method),
            ),
        )
        preps = self.prepare_jobs(todo)
        skipped = len(self.runs) - len(todo)
        self.say(
            f"sweep of {len(self.runs)} runs in {self.out}: {len(todo)} to run, {skipped} "
            f"completed or given up; {len(preps)} shared preparation job(s); "
            f"{engine.describe()}, {self.cpus} CPU(s) per job"
        )
        if self.spec.engine == "local" and self.parallel * self.cpus > _cores():
            self.say(
                f"[yellow]warning[/yellow]: {self.parallel} workers x {self.cpus} CPU(s) is more "
                f"than the {_cores()} cores here; runs will share cores and go slower"
            )
        queue_prep = dict(preps)
        self.unprepared = set(preps)
        waiting = list(todo)
        by_name = {r.name: r for r in self.runs}
        stopped, stop_time = False, 0.0
        live = self._live()
        try:
            with GracefulStop(notify=False) as stop, live:
                while queue_prep or waiting or engine.inflight():
                    if stop.stop_requested and not stopped:
                        stopped = True
                        self.say(
                            f"{stop.signal_name}: stopping; running jobs checkpoint and exit "
                            "(Ctrl-C again to abort now)"
                        )
                        queue_prep.clear()
                        waiting.clear()
                        engine.stop()
                        stop_time = time.monotonic()
                    if stopped and time.monotonic() - stop_time > STOP_GRACE_S:
                        engine.kill()  # a job ignored SIGTERM for too long
                    self._submit(engine, queue_prep, waiting)
                    for job, outcome in engine.wait(timeout=1.0):
                        if job.kind == "prepare":
                            self._prepared(job, outcome, preps, queue_prep, waiting)
                        else:
                            self._finished(by_name[job.name], job, outcome, waiting, stopped)
                    self._refresh(live)
        except KeyboardInterrupt:
            stopped = True
            engine.kill()
            self.say("aborted: running jobs killed; rerun the command to resume them")
        finally:
            m.data["invocations"][-1]["end"] = _now()
            m.save()
        rows = summary_rows(self.runs, m, self.spec.retries, blocked=self.blocked)
        write_summary(self.out, rows)
        return SweepResult(rows, stopped)

    def _submit(self, engine: Any, queue_prep: dict, waiting: list[SweepRun]) -> None:
        while engine.capacity() > 0:
            if queue_prep:
                group, configs = next(iter(queue_prep.items()))
                del queue_prep[group]
                self._start(
                    engine,
                    self.job("prepare", group, {"configs": [c.to_dict() for c in configs]}),
                    f"preparing shared data of {group}",
                )
                continue
            ready = [r for r in waiting if r.group not in self.unprepared]
            if not ready:
                return
            run = ready[0]
            waiting.remove(run)
            action = "train" if run_dir_state(run.path) == "new" else "resume"
            job = self.job(
                "run", run.name, {"run_dir": str(run.path), "config": run.config.to_dict()}
            )
            self.manifest.attempts("run", run.name).append(
                {"attempt": job.attempt, "action": action, "start": _now(), "log": job.log_path}
            )
            self.running[run.name] = "starting"
            self._start(engine, job, f"{action} {run.name} (attempt {job.attempt})")

    def _start(self, engine: Any, job: Job, message: str) -> None:
        if job.kind == "prepare":
            self.manifest.attempts("prepare", job.name).append(
                {"attempt": job.attempt, "start": _now(), "log": job.log_path}
            )
        self.manifest.save()
        engine.submit(job)
        self.say(message)

    def _close_attempt(self, kind: str, job: Job, outcome: Outcome, verdict: str, detail: str):
        attempt = self.manifest.attempts(kind, job.name)[-1]
        attempt.update(
            end=_now(),
            outcome=verdict,
            returncode=outcome.returncode,
            wall_time=round(outcome.wall_time, 2),
            host=outcome.host,
            cpus=outcome.cpus,
        )
        if detail:
            attempt["detail"] = detail
        self.manifest.save()

    def _prepared(
        self,
        job: Job,
        outcome: Outcome,
        preps: dict[str, list[CoDesignConfig]],
        queue_prep: dict,
        waiting: list[SweepRun],
    ) -> None:
        group = job.name
        if outcome.ok:
            result = json.loads(Path(job.result_path).read_text(encoding="utf-8"))
            self.manifest.entry(
                "prepare",
                group,
                done={"digests": [_digest(c) for c in preps[group]], "paths": result["paths"]},
            )
            self._close_attempt("prepare", job, outcome, "completed", "")
            self.unprepared.discard(group)
            paths = ", ".join(Path(p).name for p in result["paths"]) or "nothing to share"
            self.say(f"shared data of {group} ready in {outcome.wall_time:.0f} s ({paths})")
            return
        detail = outcome.error or f"exit code {outcome.returncode}; see {job.log_path}"
        verdict = "interrupted" if outcome.stopped else "failed"
        self._close_attempt("prepare", job, outcome, verdict, detail)
        self.prep_tries[group] = self.prep_tries.get(group, 0) + 1
        if verdict == "failed" and self.prep_tries[group] <= self.spec.retries:
            self.say(f"[red]preparing {group} failed[/red] ({detail}); retrying")
            queue_prep[group] = preps[group]
            return
        self.say(f"[red]preparing {group} {verdict}[/red] ({detail}); its runs are not started")
        for run in [r for r in waiting if r.group == group]:
            waiting.remove(run)
            self.blocked[run.name] = f"shared preparation {verdict}: {job.log_path}"

    def _finished(
        self, run: SweepRun, job: Job, outcome: Outcome, waiting: list[SweepRun], stopping: bool
    ) -> None:
        self.running.pop(run.name, None)
        status = _status(run.path)
        if status == "completed":
            verdict, detail = "completed", ""
        elif (outcome.stopped or stopping) and status != "failed":
            verdict, detail = "interrupted", "stopped by the sweep"
        elif outcome.ok and status == "running":
            verdict, detail = "interrupted", "the run stopped on a signal"
        else:
            verdict = "failed"
            detail = outcome.error or f"exit code {outcome.returncode}; see {job.log_path}"
        self._close_attempt("run", job, outcome, verdict, detail)
        if verdict == "completed":
            scores = [d["score"] for d in _designs(run.path) if d.get("score") is not None]
            best = f"best score {max(scores):.2f}" if scores else "no scores"
            self.say(f"[green]completed[/green] {run.name} in {outcome.wall_time:.0f} s, {best}")
        elif verdict == "failed":
            failures = self.manifest.failures(run.name)
            again = failures <= self.spec.retries and not stopping
            tail = f"retrying ({failures}/{self.spec.retries + 1})" if again else "giving up"
            self.say(f"[red]failed[/red] {run.name}: {detail}; {tail}")
            if again:
                waiting.append(run)
        else:
            self.say(f"[yellow]interrupted[/yellow] {run.name}: {detail}")

    # -- display ----------------------------------------------------------------------
    def _live(self) -> Any:
        if not self.live_display:
            import contextlib

            return contextlib.nullcontext()
        from rich.live import Live

        return Live(self._table(), console=self.console, refresh_per_second=1, transient=True)

    def _table(self) -> Any:
        for name in self.running:
            run = next(r for r in self.runs if r.name == name)
            self.running[name] = f"episode {_episodes_done(run.path)}/{run.total_episodes}"
        rows = summary_rows(
            self.runs, self.manifest, self.spec.retries, live=self.running, blocked=self.blocked
        )
        done = sum(r["state"] == "completed" for r in rows)
        return render_table(rows, f"sweep {self.out}: {done}/{len(rows)} completed")

    def _refresh(self, live: Any) -> None:
        if self.live_display:
            live.update(self._table())


def run_sweep(
    spec: SweepSpec,
    *,
    console: Any = None,
    live: bool | None = None,
    dry_run: bool = False,
) -> SweepResult:
    """Run (or continue) the sweep ``spec``; prints events and the summary table to
    ``console`` (a rich Console; default stdout). ``live``: a live table (default: on a
    terminal). ``dry_run``: only print the state and what would be done."""
    from rich.console import Console

    from cosil.runs.progress import is_interactive

    if console is None:
        console = Console()
        if not console.is_terminal:  # a log file: do not fold the table into 80 columns
            console = Console(width=160)
    runs = plan_runs(spec)  # validates everything before any work
    if dry_run:
        manifest = Manifest(spec.out / MANIFEST)
        rows = summary_rows(runs, manifest, spec.retries)
        for row, run in zip(rows, runs, strict=True):
            row["detail"] = _next_action(run, manifest, spec.retries)
        console.print(render_table(rows, f"sweep {spec.out} (dry run: nothing started)"))
        return SweepResult(rows, stopped=False)
    spec.out.mkdir(parents=True, exist_ok=True)
    live = is_interactive(console) if live is None else live
    with _Lock(spec.out):
        result = _Sweep(spec, runs, console, live).execute()
    done = sum(r["state"] == "completed" for r in result.rows)
    console.print(render_table(result.rows, f"sweep {spec.out}: {done}/{len(runs)} completed"))
    console.print(
        f"summary in {spec.out}/summary.csv; figures: cosil report {spec.out} --out "
        f"{spec.out}/report"
    )
    return result


def _next_action(run: SweepRun, manifest: Manifest, retries: int) -> str:
    state = run_dir_state(run.path)
    if state == "completed":
        return "skip (completed)"
    failures = manifest.failures(run.name)
    if failures > retries:
        return f"skip (gave up after {failures} failures)"
    if state == "new":
        return "train"
    return f"retry (resume; failed {failures}x)" if failures else "resume"
