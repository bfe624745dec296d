"""The scheduler: :func:`run_sweep` runs (or continues) a sweep on its directory. Shared
preparation jobs go first, then each run once its group is ready; failed jobs are retried, a
signal stops everything gracefully, and the manifest is rewritten after every event."""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cosil.coadapt.config import CoDesignConfig
from cosil.envs import cosil_command
from cosil.runs.files import check_dir, read_json
from cosil.runs.rundir import writer_pid
from cosil.sweep.engines import make_engine
from cosil.sweep.jobs import REFUSED, STOP_GRACE_S, Job, Outcome, refusal
from cosil.sweep.lock import SweepLock
from cosil.sweep.manifest import MANIFEST, Manifest, now
from cosil.sweep.plan import SweepRun, SweepSpec, available_cores, config_digest, plan_runs
from cosil.sweep.rundirs import read_designs, run_dir_state, run_status
from cosil.sweep.summary import (
    check_summary,
    live_display,
    live_table,
    render_table,
    summary_rows,
    write_summary,
)

__all__ = ["SweepResult", "run_sweep"]


@dataclasses.dataclass
class SweepResult:
    """What ``run_sweep`` ended with: the summary rows and whether it was stopped."""

    rows: list[dict[str, Any]]
    stopped: bool = False
    signal_name: str | None = None  #: the signal that stopped it (``SIGTERM``), if one did

    @property
    def ok(self) -> bool:
        return not self.stopped and all(r["state"] == "completed" for r in self.rows)


class _Sweep:
    """One invocation of the sweep: prepare jobs first, then runs as their group is ready."""

    def __init__(self, spec: SweepSpec, runs: list[SweepRun], console: Any, live: bool) -> None:
        self.spec = spec
        self.runs = runs
        self.by_name = {r.name: r for r in runs}
        self.console = console
        self.live_display = live
        self.out = spec.out
        self.manifest = Manifest(self.out / MANIFEST)
        self.parallel, self.cpus = spec.resources()
        self.running: dict[str, str] = {}  # run name -> progress text, for the live table
        self.blocked: dict[str, str] = {}  # run name -> why it is not started
        self.preps: dict[str, list[CoDesignConfig]] = {}  # group -> its distinct configs
        self.queue_prep: dict[str, list[CoDesignConfig]] = {}  # preparations not submitted yet
        self.prep_tries: dict[str, int] = {}
        self.unprepared: set[str] = set()  # groups whose runs must wait
        self.waiting: list[SweepRun] = []  # runs not submitted yet, in order
        self.stopped = False
        self.signal_name: str | None = None
        self.stop_time = 0.0

    def say(self, message: str) -> None:
        self.console.print(f"[dim]{time.strftime('%H:%M:%S')}[/dim] {message}", highlight=False)

    # -- what to do -------------------------------------------------------------------
    def pending_runs(self) -> list[SweepRun]:
        """Runs neither completed nor given up, seed-major: the first results compare every
        robot and method, and runs in flight together differ in robot or method, so they
        rarely compile the same XLA programs at once (with JAX's persistent compilation
        cache, later runs load them instead)."""
        todo = []
        for run in self.runs:
            if run_status(run.path) == "completed":
                continue
            if self.manifest.failures(run.name) > self.spec.retries:
                continue  # given up: reported as failed
            todo.append(run)
        spec = self.spec
        return sorted(
            todo,
            key=lambda r: (
                spec.seeds.index(r.seed),
                spec.robots.index(r.robot),
                spec.methods.index(r.method),
            ),
        )

    def prepare_jobs(self, todo: Sequence[SweepRun]) -> dict[str, list[CoDesignConfig]]:
        """Groups whose shared data is not known to be ready, with their distinct configs."""
        groups: dict[str, dict[str, CoDesignConfig]] = {}
        for run in todo:
            groups.setdefault(run.group, {})[config_digest(run.config)] = run.config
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
        from cosil.runs.signals import GracefulStop

        engine = make_engine(self.spec.engine, self.parallel, self.spec.address)
        try:
            return self._execute(engine)
        finally:
            engine.close()
            GracefulStop.disarm()  # an abort's cleanup ended: no watchdog (runs/signals.py)

    def _execute(self, engine: Any) -> SweepResult:
        self._open_invocation()
        self._plan(engine)
        try:
            self._loop(engine)
        except KeyboardInterrupt:
            self.stopped, self.signal_name = True, self.signal_name or "SIGINT"
            engine.kill()
            self.say("aborted: running jobs killed; rerun the command to resume them")
        finally:
            self.manifest.data["invocations"][-1]["end"] = now()
            self.manifest.save()
        rows = summary_rows(self.runs, self.manifest, self.spec.retries, blocked=self.blocked)
        write_summary(self.out, rows)
        return SweepResult(rows, self.stopped, self.signal_name)

    def _open_invocation(self) -> None:
        """Close what a killed sweep process left open, then record this invocation."""
        m = self.manifest
        orphans = m.close_orphans(self.out)
        if orphans:
            self.say(f"closed {orphans} attempt(s) left open by a sweep process that died")
        m.data["grid"] = self.spec.grid()
        m.data["invocations"].append(
            {"start": now(), "argv": list(sys.argv), "engine": self.spec.engine, "pid": os.getpid()}
        )
        for run in self.runs:
            m.entry("run", run.name, robot=run.robot, method=run.method, seed=run.seed)
        m.save()

    def _plan(self, engine: Any) -> None:
        todo = self.pending_runs()
        self.preps = self.prepare_jobs(todo)
        skipped = len(self.runs) - len(todo)
        self.say(
            f"sweep of {len(self.runs)} run{'s' * (len(self.runs) != 1)} in {self.out}: "
            f"{len(todo)} to run, {skipped} "
            f"completed or given up; {_count(len(self.preps), 'shared preparation job')}; "
            f"{engine.describe()}, {_count(self.cpus, 'CPU')} per job"
        )
        if self.spec.engine == "local" and self.parallel * self.cpus > available_cores():
            self.say(
                f"[yellow]warning[/yellow]: {self.parallel} workers x {self.cpus} CPU(s) is more "
                f"than the {available_cores()} cores here; runs will share cores and go slower"
            )
        self.queue_prep = dict(self.preps)
        self.unprepared = set(self.preps)
        self.waiting = list(todo)

    def _loop(self, engine: Any) -> None:
        from cosil.runs.signals import GracefulStop

        def table() -> Any:
            m, retries = self.manifest, self.spec.retries
            title = f"sweep {self.out}"
            return live_table(self.runs, m, retries, self.running, self.blocked, title)

        display = live_display(self.console, self.live_display, table)
        with GracefulStop(notify=False) as stop, display as refresh:
            while self.queue_prep or self.waiting or engine.inflight():
                self._check_stop(engine, stop)
                self._submit(engine)
                for job, outcome in engine.wait(timeout=1.0):
                    if job.kind == "prepare":
                        self._prepared(job, outcome)
                    else:
                        self._finished(self.by_name[job.name], job, outcome)
                refresh()

    def _check_stop(self, engine: Any, stop: Any) -> None:
        """On the first signal, submit nothing more and ask running jobs to stop."""
        if stop.stop_requested and not self.stopped:
            self.stopped, self.signal_name = True, stop.signal_name
            self.say(
                f"{stop.signal_name}: stopping; running jobs checkpoint and exit "
                "(Ctrl-C again to abort now)"
            )
            self.queue_prep.clear()
            self.waiting.clear()
            engine.stop()
            self.stop_time = time.monotonic()
        if self.stopped and time.monotonic() - self.stop_time > STOP_GRACE_S:
            engine.kill()  # a job ignored SIGTERM for too long

    # -- submitting and finishing jobs ------------------------------------------------
    def _submit(self, engine: Any) -> None:
        while engine.capacity() > 0:
            if self.queue_prep:
                group, configs = next(iter(self.queue_prep.items()))
                del self.queue_prep[group]
                job = self.job("prepare", group, {"configs": [c.to_dict() for c in configs]})
                self.manifest.attempts("prepare", group).append(
                    {"attempt": job.attempt, "start": now(), "log": job.log_path}
                )
                self._start(engine, job, f"preparing shared data of {group}")
                continue
            ready = [r for r in self.waiting if r.group not in self.unprepared]
            if not ready:
                return
            self._submit_run(engine, ready[0])

    def _submit_run(self, engine: Any, run: SweepRun) -> None:
        self.waiting.remove(run)
        action = "train" if run_dir_state(run.path) == "new" else "resume"
        job = self.job("run", run.name, {"run_dir": str(run.path), "config": run.config.to_dict()})
        self.manifest.attempts("run", run.name).append(
            {"attempt": job.attempt, "action": action, "start": now(), "log": job.log_path}
        )
        self.running[run.name] = "starting"
        self._start(engine, job, f"{action} {run.name} (attempt {job.attempt})")

    def _start(self, engine: Any, job: Job, message: str) -> None:
        self.manifest.save()  # the attempt is on record before its process exists
        engine.submit(job)
        self.say(message)

    def _prepared(self, job: Job, outcome: Outcome) -> None:
        group = job.name
        if outcome.ok:
            result = read_json(job.result_path)
            digests = [config_digest(c) for c in self.preps[group]]
            self.manifest.entry(
                "prepare", group, done={"digests": digests, "paths": result["paths"]}
            )
            self.manifest.close_attempt("prepare", group, outcome, "completed", "")
            self.unprepared.discard(group)
            paths = ", ".join(Path(p).name for p in result["paths"]) or "nothing to share"
            self.say(f"shared data of {group} ready in {outcome.wall_time:.0f} s ({paths})")
            return
        detail = _failure(job, outcome)
        signalled = (outcome.returncode or 0) > 128  # the job exits 128 + a signal it obeyed
        verdict = "interrupted" if outcome.stopped or signalled else "failed"
        self.manifest.close_attempt("prepare", group, outcome, verdict, detail)
        self.prep_tries[group] = self.prep_tries.get(group, 0) + 1
        retry = outcome.returncode != REFUSED and self.prep_tries[group] <= self.spec.retries
        if verdict == "failed" and retry:
            self.say(f"[red]preparing {group} failed[/red] ({detail}); retrying")
            self.queue_prep[group] = self.preps[group]
            return
        self.say(f"[red]preparing {group} {verdict}[/red] ({detail}); its runs are not started")
        for run in [r for r in self.waiting if r.group == group]:
            self.waiting.remove(run)
            self.blocked[run.name] = f"shared preparation {verdict}: {job.log_path}"

    def _finished(self, run: SweepRun, job: Job, outcome: Outcome) -> None:
        self.running.pop(run.name, None)
        status = run_status(run.path)
        if status == "completed":
            verdict, detail = "completed", ""
        elif (outcome.stopped or self.stopped) and status != "failed":
            verdict, detail = "interrupted", "stopped by the sweep"
        elif (outcome.ok and status == "running") or status == "stopped":
            verdict, detail = "interrupted", "the run stopped on a signal"
        else:
            verdict = "failed"
            detail = _failure(job, outcome)
        self.manifest.close_attempt("run", run.name, outcome, verdict, detail)
        if verdict == "completed":
            scores = [d["score"] for d in read_designs(run.path) if d.get("score") is not None]
            best = f"best score {max(scores):.2f}" if scores else "no scores"
            self.say(f"[green]completed[/green] {run.name} in {outcome.wall_time:.0f} s, {best}")
        elif verdict == "failed":
            failures = self.manifest.failures(run.name)
            again = failures <= self.spec.retries and not self.stopped
            again = again and outcome.returncode != REFUSED  # it would refuse again
            tail = f"retrying ({failures}/{self.spec.retries + 1})" if again else "giving up"
            self.say(f"[red]failed[/red] {run.name}: {detail}; {tail}")
            if again:
                self.waiting.append(run)
        else:
            self.say(f"[yellow]interrupted[/yellow] {run.name}: {detail}")


def _failure(job: Job, outcome: Outcome) -> str:
    """What to say of a failed job: its refusal where it refused, else its exit and log."""
    if outcome.error:
        return outcome.error
    if outcome.returncode == REFUSED and (why := refusal(job.log_path)):
        return f"refused: {why} (see {job.log_path})"
    return f"exit code {outcome.returncode}; see {job.log_path}"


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
    check_summary(spec.out)
    Manifest(spec.out / MANIFEST)  # a bad record: refused before any directory is made
    if "cache_dir" not in spec.overrides and os.path.lexists(spec.out / ".cache"):
        check_dir(spec.out / ".cache")  # the sweep's own cache: a planted link is refused
    if dry_run:
        return _dry_run(spec, runs, console)
    spec.out.mkdir(parents=True, exist_ok=True)
    live = is_interactive(console) if live is None else live
    with SweepLock(spec.out):
        result = _Sweep(spec, runs, console, live).execute()
    done = sum(r["state"] == "completed" for r in result.rows)
    console.print(render_table(result.rows, f"sweep {spec.out}: {done}/{len(runs)} completed"))
    console.print(closing_line(spec))
    return result


def closing_line(spec: SweepSpec) -> str:
    """Where the summary is and the command that draws the figures (a robot of the user's
    own: with its modules, which the report imports)."""
    cosil = cosil_command(*spec.robots)
    figures = f"{cosil} report {spec.out} --out {spec.out}/report"
    return f"summary in {spec.out}/summary.csv; figures: {figures}"


def _dry_run(spec: SweepSpec, runs: list[SweepRun], console: Any) -> SweepResult:
    """Each run's state and what a real invocation would do with it; nothing is written."""
    manifest = Manifest(spec.out / MANIFEST)
    # A run another process is writing now (a sweep going on) is running, not interrupted.
    writers = {run.name: writer_pid(run.path) for run in runs}
    live = {n: f"none: PID {pid} is writing it" for n, pid in writers.items() if pid is not None}
    rows = summary_rows(runs, manifest, spec.retries, live=live)
    for row, run in zip(rows, runs, strict=True):
        row["detail"] = live.get(run.name) or _next_action(run, manifest, spec.retries)
    console.print(render_table(rows, f"sweep {spec.out} (dry run: nothing started)"))
    return SweepResult(rows, stopped=False)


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


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'s' * (n != 1)}"
