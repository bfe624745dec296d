"""Sweeps: a grid of real smoke runs on the local engine and on a loopback Ray instance, a sweep
killed and rerun, and the scheduler's retry and shared-preparation bookkeeping."""

from __future__ import annotations

import argparse
import atexit
import csv
import json
import logging
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from cosil.cli import main as cli_main
from cosil.cli import sweep as sweep_cli
from cosil.coadapt.presets import make_config
from cosil.runs.rundir import RunDir, WriterLock
from cosil.sweep import SweepSpec, parse_seeds, plan, plan_runs, run_sweep, scheduler, spawn
from cosil.sweep.jobs import Job, Outcome
from cosil.sweep.manifest import Manifest

# One robot: 4 runs are enough for 2 workers to overlap and for a kill to catch one in flight;
# 2 seeds give 2 shared-preparation groups, each with a method that needs its expert and one
# that does not.
ROBOTS, METHODS, SEEDS = ("walker",), ("cosil", "coadapt"), (0, 1)
NAMES = [f"{r}-{m}-seed{s}" for r in ROBOTS for m in METHODS for s in SEEDS]
# The Ray engine runs seed 0's group only: a preparation job and a run with and one without
# its expert, each compared with the local engine's.
RAY_NAMES = [n for n in NAMES if n.endswith("-seed0")]
# The smoke preset, one optimised design after the bootstrap one: every step of Algorithm 1.
FAST = ["--designs", "1"]
# A guard against a hang, not a speed limit: under `make test` the sweep's 2 workers share the
# 2 cores with another test process, and on a loaded machine a sweep can take many minutes.
HANG_S = 1800


def sweep_cmd(out: Path, *extra: str, seeds: str = "0-1") -> list[str]:
    return [
        sys.executable, "-m", "cosil.cli", "sweep",
        "--robots", *ROBOTS, "--methods", *METHODS, "--seeds", seeds,
        "--preset", "smoke", *FAST, "--out", str(out), *extra,
    ]  # fmt: skip


#: The sweeps' own temporary directory: their core locks (which pin each worker to a core) are
#: then this suite's, not shared with a sweep the machine may be running meanwhile.
SWEEP_TMP = tempfile.mkdtemp(prefix="cosil-test-sweep-")
atexit.register(shutil.rmtree, SWEEP_TMP, True)


def env() -> dict[str, str]:
    return {**os.environ, "CI": "true", "TMPDIR": SWEEP_TMP}


def run_results(run_dir: Path) -> tuple[list, list[str]]:
    """What must not depend on the engine: each design's id, design, score and episodes, and
    every metrics row but its wall time."""
    designs = [json.loads(x) for x in (run_dir / "designs.jsonl").read_text().splitlines()]
    keys = ("design_id", "design", "score", "episodes")
    metrics = [line.rsplit(",", 1)[0] for line in (run_dir / "metrics.csv").read_text().split()]
    return [{k: d[k] for k in keys} for d in designs], metrics


def manifest(out: Path) -> dict:
    return json.loads((out / "sweep.json").read_text())


def status(run_dir: Path) -> str:
    return (run_dir / "status").read_text().split("\n", 1)[0]


def assert_all_completed(out: Path, names: list[str] = NAMES) -> list[dict[str, str]]:
    for name in names:
        assert status(out / name) == "completed", name
    with open(out / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["run"] for r in rows] == names
    assert all(r["state"] == "completed" for r in rows)
    for r in rows:  # the run's best design score, as its designs.jsonl holds them
        scores = [json.loads(line)["score"] for line in (out / r["run"] / "designs.jsonl").open()]
        assert float(r["best_score"]) == pytest.approx(max(scores), rel=1e-6)
    assert all(r["designs_done"] == r["designs_total"] == "2" for r in rows)
    assert all(float(r["wall_time_s"]) > 0 for r in rows)
    return rows


def expert_trainings(out: Path, names: list[str]) -> int:
    """How many times an expert was trained in the sweep: the line the training ends with, in
    every job's console output and every run's log."""
    logs = [p.read_text() for p in (out / ".sweep" / "logs").glob("*.log")]
    logs += [(out / n / "log.txt").read_text() for n in names]
    return sum(text.count("expert demonstrations (mean return") for text in logs)


def assert_experts_trained_once(out: Path, names: list[str] = NAMES) -> None:
    experts = sorted((out / ".cache" / "experts").glob("*.npz"))
    groups = {n.rsplit("-", 1)[1] for n in names}
    assert len(experts) == len(ROBOTS) * len(groups)  # one per (robot, seed) group
    assert expert_trainings(out, names) == len(experts)
    for name in names:  # the imitation runs find it in the cache; coadapt needs none
        log = (out / name / "log.txt").read_text()
        assert ("expert demonstrations from the cache" in log) == ("-cosil-" in name), name


def wait_for(predicate, proc: subprocess.Popen, timeout: float = HANG_S) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert proc.poll() is None, "the sweep finished before it could be killed"
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def stamps(run_dir: Path) -> list[int]:
    return [(run_dir / f).stat().st_mtime_ns for f in ("status", "metrics.csv", "designs.jsonl")]


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory) -> dict:
    """The grid on the local engine with 2 workers: killed (the whole process group, SIGKILL)
    once a run has completed, then the same command again until it finishes."""
    out = tmp_path_factory.mktemp("local") / "sweep"
    proc = subprocess.Popen(
        sweep_cmd(out, "--parallel", "2"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env(),
        start_new_session=True,  # the sweep and its workers: one process group to kill
    )

    def completed() -> list[str]:
        return [
            n for n in NAMES if (out / n / "status").exists() and status(out / n) == "completed"
        ]

    def started() -> list[str]:
        return [n for n in NAMES if (out / n / "meta.json").exists()]

    def preparations_done() -> bool:  # so that the kill cannot hit an expert being trained
        prep = manifest(out)["prepare"] if (out / "sweep.json").exists() else {}
        return len(prep) == len(ROBOTS) * len(SEEDS) and all(p.get("done") for p in prep.values())

    try:
        # A run completed, another one under way (it has started: meta.json is written).
        wait_for(
            lambda: (
                len(completed()) >= 1 and len(started()) > len(completed()) and preparations_done()
            ),
            proc,
        )
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    time.sleep(0.5)  # the workers got the same SIGKILL; let the kernel finish them
    killed = {
        "finished": {n: stamps(out / n) for n in completed()},
        "started": started(),
    }
    start = time.monotonic()
    rerun = subprocess.run(
        sweep_cmd(out, "--parallel", "2"), capture_output=True, text=True, env=env(), timeout=HANG_S
    )
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    return {
        "out": out,
        "killed": killed,
        "console": rerun.stdout,
        "rerun_s": time.monotonic() - start,
    }


# ----------------------------------------------------------------- real sweeps
@pytest.mark.slow
def test_local_sweep_completes_with_two_workers(local_sweep):
    out = local_sweep["out"]
    assert_all_completed(out)
    m = manifest(out)
    # Attempts the sweep saw end (not those the kill cut short) say where they ran: each
    # worker pinned to a core of its own (2 workers on this 2-core machine).
    attempts = [a for n in NAMES for a in m["runs"][n]["attempts"] if "returncode" in a]
    assert len(attempts) >= len(NAMES) - 2
    if len(os.sched_getaffinity(0)) >= 2:
        assert all(a["cpus"] is not None and len(a["cpus"]) == 1 for a in attempts)
    # Two workers: in the rerun, some runs overlapped and never more than 2 at once.
    rerun = [a for a in attempts if a["outcome"] == "completed"]
    rerun = [a for a in rerun if a["start"] >= m["invocations"][-1]["start"]]
    events = sorted([(a["start"], 1) for a in rerun] + [(a["end"], -1) for a in rerun])
    level = peak = 0
    for _, step in events:  # at equal times an end sorts first: no overlap is invented
        level += step
        peak = max(peak, level)
    assert peak == 2
    assert_experts_trained_once(out)
    console = local_sweep["console"]
    assert "best score" in console and f"{len(NAMES)}/{len(NAMES)} completed" in console


@pytest.mark.slow
def test_killed_sweep_rerun_finishes_without_redoing_finished_runs(local_sweep):
    out, killed = local_sweep["out"], local_sweep["killed"]
    finished = killed["finished"]
    assert 1 <= len(finished) < len(NAMES)
    m = manifest(out)
    for n, before in finished.items():  # not redone: untouched files, a single attempt
        assert stamps(out / n) == before, n
        assert len(m["runs"][n]["attempts"]) == 1, n
    interrupted = set(killed["started"]) - set(finished)
    assert interrupted  # two workers: another run was in flight when the sweep was killed
    for n in interrupted:  # resumed in its own directory
        attempts = m["runs"][n]["attempts"]
        assert [a["outcome"] for a in attempts] == ["interrupted", "completed"], n
        assert attempts[1]["action"] == "resume", n
    assert "left open by a sweep process that died" in local_sweep["console"]


def test_report_reads_a_sweep_directory(local_sweep, tmp_path):
    from cosil.analysis.report import build_report

    # 200 resamples per interval (not 2000): what is tested here is which runs it reads.
    report = build_report(
        [local_sweep["out"]], tmp_path / "report", strips=False, videos=False, bootstrap_reps=200
    )
    runs = sorted(Path(p).name for p in report.data["runs"])
    assert runs == sorted(NAMES)  # run directories only: .cache and .sweep are not runs
    assert (tmp_path / "report" / "index.html").is_file()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def ray_head():
    pytest.importorskip("ray", reason="Ray is not installed (pip install -e '.[ray]')")
    ray_bin = Path(sys.executable).with_name("ray")
    port = free_port()
    # Ray's socket paths must stay under 107 characters: a short directory of its own.
    temp_dir = tempfile.mkdtemp(prefix="cosil-ray-")
    # Ray's token authentication stays on, with a throwaway token of this test's own.
    token = Path(temp_dir) / "token"
    token.write_text(secrets.token_hex(32))
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)  # for the head and the sweep it runs
    head = subprocess.Popen(
        [
            str(ray_bin), "start", "--head", "--block", "--node-ip-address=127.0.0.1",
            f"--port={port}", "--num-cpus=2", "--num-gpus=0", "--include-dashboard=false",
            "--disable-usage-stats", "--object-store-memory=200000000",
            f"--temp-dir={temp_dir}",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**env(), "RAY_USAGE_STATS_ENABLED": "0"},
        start_new_session=True,  # every Ray process it starts is in this session
    )  # fmt: skip
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            assert head.poll() is None, "ray start exited"
            probe = subprocess.run(
                [str(ray_bin), "status", f"--address={address}"], capture_output=True, env=env()
            )
            if probe.returncode == 0:
                break
            assert time.monotonic() < deadline, "the Ray head did not come up"
            time.sleep(1)
        yield address
    finally:
        head.terminate()  # --block: ray start stops the processes it started
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait()
        # Ray's processes stay in the process group of `ray start` (its session): none may
        # outlive the test; whatever is slow to go is killed through that group.
        deadline = time.monotonic() + 30
        try:
            while True:
                os.killpg(head.pid, signal.SIGKILL if time.monotonic() > deadline else 0)
                time.sleep(0.5)
        except ProcessLookupError:
            pass
        os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
        shutil.rmtree(temp_dir, ignore_errors=True)


@pytest.mark.slow
def test_ray_sweep_on_loopback_matches_the_local_engine(local_sweep, ray_head, tmp_path):
    out = tmp_path / "sweep"
    done = subprocess.run(
        sweep_cmd(out, "--engine", "ray", "--address", ray_head, "--cpus-per-run", "1", seeds="0"),
        capture_output=True,
        text=True,
        env=env(),
        timeout=HANG_S,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "ray at 127.0.0.1" in done.stdout
    assert_all_completed(out, RAY_NAMES)
    assert_experts_trained_once(out, RAY_NAMES)  # the preparation job ran as a Ray task too
    # The same runs as the local engine's (which were killed and resumed on the way).
    for n in RAY_NAMES:
        assert run_results(out / n) == run_results(local_sweep["out"] / n), n


# ------------------------------------------------------------ grid and command line
def test_seed_syntax():
    assert parse_seeds(["0-3"]) == [0, 1, 2, 3]
    assert parse_seeds(["0", "2", "5-6", "2"]) == [0, 2, 5, 6]
    assert parse_seeds(["1,3"]) == [1, 3]
    for bad in ("x", "3-1", "-1", ""):
        with pytest.raises(ValueError, match="seeds"):
            parse_seeds([bad])


def test_parser_builds_the_grid_and_config_overrides(tmp_path):
    parser = argparse.ArgumentParser(prog="cosil")
    sweep_cli.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        ["sweep", "--robots", "walker", "--methods", "coil", "cosil", "--out", str(tmp_path),
         "--preset", "smoke", "--designs", "1", "--episodes-per-design", "2"]
    )  # fmt: skip
    spec = sweep_cli.spec_from_args(args)
    assert (spec.robots, spec.methods, spec.seeds) == (["walker"], ["coil", "cosil"], [0, 1, 2, 3])
    assert spec.overrides == {"designs": 1, "episodes_per_design": 2}
    runs = plan_runs(spec)
    assert [r.name for r in runs][:2] == ["walker-coil-seed0", "walker-coil-seed1"]
    cache = str(tmp_path.resolve() / ".cache")  # the sweep's, given to every run
    wanted = make_config(
        "walker", "coil", "smoke", 0, designs=1, episodes_per_design=2, cache_dir=cache
    )
    assert runs[0].config == wanted
    assert runs[0].total_designs == 2 and runs[0].total_episodes == 4  # 1 bootstrap + 1 design
    assert runs[0].path == tmp_path.resolve() / "walker-coil-seed0"


@pytest.mark.parametrize(
    ("flag", "value", "allowed"),
    [("--robots", "dog", "halfcheetah"), ("--methods", "sac", "coadapt")],
)
def test_unknown_names_fail_at_once(tmp_path, capsys, flag, value, allowed):
    args = ["--robots", "walker", "--methods", "cosil", "--out", str(tmp_path / "s")]
    args[args.index(flag) + 1] = value
    assert cli_main(["sweep", *args]) == 2
    err = capsys.readouterr().err
    assert repr(value) in err and allowed in err and "Traceback" not in err
    assert not (tmp_path / "s").exists()  # no work, not even the directory


def test_a_changed_config_is_refused_before_any_work(tmp_path):
    spec = SweepSpec(["walker"], ["coadapt"], [0], tmp_path / "s", preset="smoke")
    other = make_config("walker", "coadapt", "smoke", 0, designs=7)
    RunDir.create(tmp_path / "s" / "walker-coadapt-seed0", other.to_dict())
    with pytest.raises(ValueError, match=r"walker-coadapt-seed0.*designs: stored 7, now 2"):
        plan_runs(spec)
    quick = make_config("walker", "coadapt", "quick", 0)  # another preset: many fields differ
    RunDir.create(tmp_path / "q" / "walker-coadapt-seed0", quick.to_dict())
    spec = SweepSpec(["walker"], ["coadapt"], [0], tmp_path / "q", preset="smoke")
    first = r"\(preset: stored 'quick', now 'smoke'; .*; and \d+ more fields\)"
    with pytest.raises(ValueError, match=first):
        plan_runs(spec)


def test_workers_share_the_cores_without_oversubscribing(tmp_path, monkeypatch):
    monkeypatch.setattr(plan, "available_cores", lambda: 8)
    spec = lambda **kw: SweepSpec(["walker"], ["cosil"], [0], tmp_path, **kw)  # noqa: E731
    assert spec().resources() == (8, 1)
    assert spec(parallel=2).resources() == (2, 4)
    assert spec(cpus_per_run=3).resources() == (2, 3)
    assert spec(engine="ray", address="127.0.0.1:6379").resources() == (None, 1)
    with pytest.raises(ValueError, match="address"):
        spec(address="127.0.0.1:6379")  # only with engine ray
    with pytest.raises(ValueError, match="gpus_per_run: 1.0 is only allowed with engine ray"):
        spec(gpus_per_run=1.0)  # the local workers would silently not use it


def test_ray_is_never_started_privately(tmp_path, monkeypatch, capsys):
    """Ray listens on every interface, so cosil only joins a cluster its user secured."""
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    args = ["--robots", "walker", "--methods", "cosil", "--out", str(tmp_path / "s")]
    assert cli_main(["sweep", *args, "--engine", "ray"]) == 2
    err = capsys.readouterr().err
    assert "address" in err and "secured" in err and "engine local" in err
    assert not (tmp_path / "s").exists()


# ------------------------------------------------- scheduler with a scripted engine
class ScriptedEngine:
    """Stands in for the local engine: each job "runs" at once with a scripted outcome."""

    name = "scripted"

    def __init__(self, fail: dict[str, int], signalled: tuple[str, ...] = ()) -> None:
        self.fail = dict(fail)  # run name -> how many attempts fail before one succeeds
        self.signalled = set(signalled)  # runs a signal from outside the sweep stops once
        self.parallel = 2
        self.done: list = []
        self.jobs: list = []

    def describe(self) -> str:
        return "scripted"

    def capacity(self) -> int:
        return self.parallel - len(self.done)

    def inflight(self) -> int:
        return len(self.done)

    def submit(self, job) -> None:
        self.jobs.append(job)
        if job.kind == "prepare":
            Path(job.result_path).parent.mkdir(parents=True, exist_ok=True)
            Path(job.result_path).write_text(json.dumps({"paths": []}))
            self.done.append((job, Outcome(0, 0.5, "host", [0])))
            return
        path = Path(job.payload["run_dir"])
        run = RunDir(path) if path.exists() else RunDir.create(path, job.payload["config"])
        if job.name in self.signalled:  # e.g. stopped in its shared bootstrap: exit 143
            self.signalled.discard(job.name)
            run.set_status("stopped", "scripted")
            run.release()
            self.done.append((job, Outcome(143, 0.5, "host", [0])))
            return
        failing = self.fail.get(job.name, 0) > 0
        self.fail[job.name] = self.fail.get(job.name, 0) - 1
        run.set_status("failed" if failing else "completed", "scripted")
        run.release()  # as a worker process exits
        self.done.append((job, Outcome(1 if failing else 0, 0.5, "host", [0])))

    def wait(self, timeout: float):
        done, self.done = self.done, []
        return done

    def stop(self) -> None:
        pass

    def kill(self) -> None:
        pass

    def close(self) -> None:
        pass


def test_failed_runs_are_retried_up_to_the_limit_across_reruns(tmp_path, monkeypatch):
    from rich.console import Console

    spec = SweepSpec(["walker"], ["cosil", "coadapt"], [0, 1], tmp_path / "s", preset="smoke")
    spec.retries = 1
    engine = ScriptedEngine({"walker-cosil-seed0": 99, "walker-coadapt-seed1": 1})
    monkeypatch.setattr(scheduler, "make_engine", lambda *a: engine)
    console = Console(file=open(os.devnull, "w"))  # noqa: SIM115

    result = run_sweep(spec, console=console, live=False)
    states = {r["run"]: (r["state"], r["attempts"]) for r in result.rows}
    assert states == {
        "walker-cosil-seed0": ("failed", 2),  # 1 + retries attempts, then given up
        "walker-cosil-seed1": ("completed", 1),
        "walker-coadapt-seed0": ("completed", 1),
        "walker-coadapt-seed1": ("completed", 2),  # failed once, retried
    }
    assert not result.ok
    # One preparation job per (robot, seed), each with the distinct configs of its group.
    preps = [j for j in engine.jobs if j.kind == "prepare"]
    assert sorted(j.name for j in preps) == ["walker-seed0", "walker-seed1"]
    assert all({c["method"] for c in j.payload["configs"]} == {"cosil", "coadapt"} for j in preps)
    # Prepare jobs come before the runs of their group.
    order = [j.name for j in engine.jobs]
    assert order.index("walker-seed0") < order.index("walker-cosil-seed0")

    engine.jobs.clear()
    plan = run_sweep(spec, console=console, dry_run=True)  # what a rerun would do
    assert {r["run"]: r["detail"] for r in plan.rows} == {
        "walker-cosil-seed0": "skip (gave up after 2 failures)",
        "walker-cosil-seed1": "skip (completed)",
        "walker-coadapt-seed0": "skip (completed)",
        "walker-coadapt-seed1": "skip (completed)",
    }
    # A run another process is writing now shows as running (read without taking its lock).
    writing = WriterLock(tmp_path / "s" / "walker-coadapt-seed1")
    plan = run_sweep(spec, console=console, dry_run=True)
    row = next(r for r in plan.rows if r["run"] == "walker-coadapt-seed1")
    assert (row["state"], row["detail"]) == ("running", f"none: PID {os.getpid()} is writing it")
    writing.release()
    # A config.json from a cosil without a later field reads that field at its default.
    config_path = tmp_path / "s" / "walker-cosil-seed1" / "config.json"
    older = json.loads(config_path.read_text())
    assert older.pop("design_sequence") == []
    config_path.write_text(json.dumps(older))
    run_sweep(spec, console=console, dry_run=True)  # no "differs from this sweep's config"
    # One older than surrogate_states chose over swapped start states: not today's default.
    config_path.write_text(json.dumps({k: v for k, v in older.items() if k != "surrogate_states"}))
    with pytest.raises(ValueError, match="surrogate_states: stored 'swapped', now 'candidate'"):
        run_sweep(spec, console=console, dry_run=True)
    config_path.write_text(json.dumps(older | {"episodes_per_design": 99}))  # a changed one
    with pytest.raises(ValueError, match="episodes_per_design: stored 99"):
        run_sweep(spec, console=console, dry_run=True)
    config_path.write_text(json.dumps(older))
    result = run_sweep(spec, console=console, live=False)
    assert engine.jobs == []  # completed runs skipped, the given-up one not retried
    row = next(r for r in result.rows if r["run"] == "walker-cosil-seed0")
    assert row["state"] == "failed" and "gave up after 2 failures" in row["detail"]
    spec.retries = 2  # a higher limit on the rerun gives the failed run one more attempt
    run_sweep(spec, console=console, live=False)
    assert [j.name for j in engine.jobs if j.kind == "run"] == ["walker-cosil-seed0"]
    assert [j.name for j in engine.jobs if j.kind == "prepare"] == []  # shared data is ready
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())["runs"]
    assert [r["attempts"] for r in summary if r["run"] == "walker-cosil-seed0"] == [3]


def test_a_run_stopped_by_a_signal_from_outside_is_interrupted_not_failed(tmp_path, monkeypatch):
    """A batch scheduler's SIGTERM to one job (exit 143, status stopped) spends no retry."""
    from rich.console import Console

    spec = SweepSpec(["walker"], ["coadapt"], [0], tmp_path / "s", preset="smoke")
    spec.retries = 0
    engine = ScriptedEngine({}, signalled=("walker-coadapt-seed0",))
    monkeypatch.setattr(scheduler, "make_engine", lambda *a: engine)
    console = Console(file=open(os.devnull, "w"))  # noqa: SIM115
    (row,) = run_sweep(spec, console=console, live=False).rows
    assert row["state"] == "interrupted", row
    (row,) = run_sweep(spec, console=console, live=False).rows  # the same command continues it
    assert row["state"] == "completed", row


# ------------------------------------------------ a colleague's (or a stranger's) sweep folder
GOOD_ATTEMPT = {"attempt": 1, "action": "train", "start": "2024-05-01T12:00:00+00:00"}
R = "runs.walker-cosil-seed0"


def sweep_json(runs: dict | None = None, prepare: dict | None = None, **fields) -> str:
    attempts = [{**GOOD_ATTEMPT, **fields}] if fields else [{"outcome": None}]
    runs = {"walker-cosil-seed0": {"attempts": attempts}} if runs is None else runs
    return json.dumps({"invocations": [], "runs": runs, "prepare": prepare or {}})


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (sweep_json(), f"{R}.attempts[0].start is missing; expected an ISO 8601 time stamp"),
        (sweep_json(start=5), f"{R}.attempts[0].start = 5; expected an ISO 8601"),
        (sweep_json(start="yesterday"), f'{R}.attempts[0].start = "yesterday"; expected'),
        (sweep_json(log=7), f"{R}.attempts[0].log = 7; expected a path"),
        (sweep_json(log="a\0b"), f"{R}.attempts[0].log = "),
        (sweep_json(outcome="won"), f'{R}.attempts[0].outcome = "won"; expected null'),
        (sweep_json(outcome=[]), f"{R}.attempts[0].outcome = []; expected null"),
        (sweep_json(wall_time="9"), f'{R}.attempts[0].wall_time = "9"; expected a number'),
        (sweep_json(returncode=1.5), f"{R}.attempts[0].returncode = 1.5; expected an integer"),
        (sweep_json(cpus=["0"]), f'{R}.attempts[0].cpus = ["0"]; expected a list of core'),
        (sweep_json(attempt=True), f"{R}.attempts[0].attempt = true; expected a positive"),
        (sweep_json(action="rm -rf"), f"{R}.attempts[0].action = \"rm -rf\"; expected 'train'"),
        (sweep_json(detail={}), f"{R}.attempts[0].detail = {{}}; expected a string"),
        (sweep_json(end=None), f"{R}.attempts[0].end = null; expected an ISO 8601"),
        (sweep_json({"walker-cosil-seed0": {"attempts": [1]}}), f"{R}.attempts[0] = 1"),
        (sweep_json({"walker-cosil-seed0": []}), f"{R} = []; expected a JSON object"),
        (sweep_json({"../../etc": {"attempts": []}}), 'runs has a job named "../../etc"'),
        (sweep_json({"a/b": {"attempts": []}}), 'runs has a job named "a/b"; expected a plain'),
        (sweep_json({"": {"attempts": []}}), 'runs has a job named ""'),
        (sweep_json({".": {"attempts": []}}), 'runs has a job named "."'),
        (sweep_json({"a\0": {"attempts": []}}), 'runs has a job named "a\\u0000"'),
        (sweep_json({}, {"w": {"attempts": [], "done": 3}}), "prepare.w.done = 3; expected"),
        (sweep_json({}, {"w": {"attempts": [], "done": {"paths": [1]}}}), "prepare.w.done.paths"),
        (sweep_json({}, {"..": {"attempts": []}}), 'prepare has a job named ".."'),
    ],
)
def test_a_hostile_manifest_is_refused_naming_the_field_and_value(tmp_path, text, expected):
    (tmp_path / "sweep.json").write_text(text)
    with pytest.raises(ValueError) as info:
        Manifest(tmp_path / "sweep.json")
    assert str(info.value).startswith(f"{tmp_path / 'sweep.json'}: "), info.value
    assert expected in str(info.value), info.value


def test_a_manifest_as_the_sweep_writes_it_is_read_and_its_orphans_closed(tmp_path):
    attempts = [
        {**GOOD_ATTEMPT, "log": str(tmp_path / "l"), "end": "2024-05-01T12:01:00+00:00"}
        | {"outcome": "failed", "returncode": 1, "wall_time": 60.0, "host": "h", "cpus": [0]}
        | {"detail": "exit code 1"},
        {**GOOD_ATTEMPT, "attempt": 2, "action": "resume", "outcome": None},
    ]
    prepare = {"walker-seed0": {"attempts": [dict(GOOD_ATTEMPT)], "done": None}}
    (tmp_path / "sweep.json").write_text(
        sweep_json({"walker-cosil-seed0": {"attempts": attempts}}, prepare)
    )
    m = Manifest(tmp_path / "sweep.json")
    assert m.close_orphans(tmp_path) == 2  # a preparation with no log recorded: no estimate
    assert [a["outcome"] for a in m.attempts("run", "walker-cosil-seed0")] == [
        "failed",
        "interrupted",
    ]


def test_sweep_on_a_hostile_manifest_is_one_error_line_before_any_directory(tmp_path, capsys):
    from test_probe_readers import error_of

    out = tmp_path / "sw2"
    out.mkdir()
    (out / "sweep.json").write_text(sweep_json())  # an open attempt with no start
    argv = ["sweep", "--robots", "walker", "--methods", "cosil", "--seeds", "0"]
    err = error_of(capsys, [*argv, "--preset", "smoke", "--out", str(out)])
    assert f"sweep.json: {R}.attempts[0].start is missing" in err
    assert sorted(p.name for p in out.iterdir()) == ["sweep.json"]  # no .sweep, no lock


def test_a_worker_never_imports_modules_planted_in_the_working_directory(tmp_path, monkeypatch):
    """``python -c`` would put the working directory first on sys.path: the worker's boot
    imports ctypes and signal, which a copied sweep folder could hold."""
    for module in ("ctypes", "signal"):
        marker = tmp_path / f"imported-{module}"
        (tmp_path / f"{module}.py").write_text(f"open({str(marker)!r}, 'w').close()\n")
    (tmp_path / "tmp").mkdir()
    (tmp_path / "s").mkdir()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))  # private core locks
    real_env = spawn.child_env

    def env(*args, **kwargs):  # the -P flag, not PYTHONSAFEPATH, must keep them out
        env = {k: v for k, v in real_env(*args, **kwargs).items() if k != "PYTHONSAFEPATH"}
        return env | {"COSIL_SWEEP_PARENT": "0"}  # the boot exits 75 before importing cosil

    monkeypatch.setattr(spawn, "child_env", env)
    logs = tmp_path / "s" / ".sweep" / "logs"
    job = Job("run", "walker-cosil-seed0", 1, {}, str(logs / "x.1.log"), str(logs / "x.json"))
    running = spawn.spawn(job)
    try:
        assert running.proc.wait(timeout=60) == 75, (logs / "x.1.log").read_text()
    finally:
        running.log.close()
    assert not list(tmp_path.glob("imported-*"))


@pytest.fixture
def core_locks(tmp_path, monkeypatch, caplog):
    """acquire_cores on 4 cores, its lock folder under ``tmp_path``; the warnings in caplog."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
    logger = logging.getLogger("cosil.sweep.spawn")
    logger.addHandler(caplog.handler)
    yield tmp_path / f"cosil-cores-{os.getuid()}"
    logger.removeHandler(caplog.handler)


def test_core_locks_live_in_a_private_folder(core_locks):
    cores, fds = spawn.acquire_cores(2)
    for fd in fds:
        os.close(fd)
    assert cores == [0, 1]
    assert core_locks.stat().st_mode & 0o777 == 0o700
    assert sorted(p.name for p in core_locks.iterdir()) == ["core-0.lock", "core-1.lock"]


def test_our_core_lock_folder_made_under_a_loose_umask_is_made_private(core_locks) -> None:
    core_locks.mkdir()
    core_locks.chmod(0o777)
    cores, fds = spawn.acquire_cores(1)
    for fd in fds:
        os.close(fd)
    assert len(cores) == 1
    assert core_locks.stat().st_mode & 0o777 == 0o700


@pytest.mark.parametrize("planted", ["link", "file"])
def test_a_core_lock_folder_not_ours_alone_is_not_used(core_locks, tmp_path, caplog, planted):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir(mode=0o700)
    if planted == "link":
        core_locks.symlink_to(elsewhere)
    else:
        core_locks.write_text("")
    assert spawn.acquire_cores(1) == ([], [])  # unpinned, the sweep goes on
    assert not list(elsewhere.iterdir())  # nothing made through the link
    assert core_locks.is_symlink() or core_locks.read_text() == ""  # what was planted, as it was
    why = {
        "link": "it is a symbolic link",
        "file": "it is not a directory",
    }
    assert f"{core_locks}: not used for core locks ({why[planted]}); jobs run without core" in (
        caplog.text
    )


def test_a_link_planted_as_a_core_lock_is_not_followed(core_locks, tmp_path, caplog):
    core_locks.mkdir(mode=0o700)
    (core_locks / "core-0.lock").symlink_to(tmp_path / "victim")
    assert spawn.acquire_cores(1) == ([], [])
    assert not (tmp_path / "victim").exists()
    assert "core-0.lock cannot be opened" in caplog.text
