"""Runs that survive: SIGKILL anywhere (and at chosen points: expert, bootstrap, checkpoint
write), SIGTERM, corrupt checkpoints, refusing to overwrite."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cosil.coadapt.presets import make_config
from cosil.runs.atomic import TMP_SUFFIX
from cosil.runs.cache import bootstrap_dir, expert_cache_path
from cosil.runs.checkpoint import verify
from cosil.runs.lifecycle import load_state, resume

ROBOT, METHOD = "halfcheetah", "cosil"
FLAGS = ["--preset", "smoke", "--checkpoint-minutes", "1e-6"]  # a checkpoint every episode


def config(tmp_path: Path):
    return make_config(
        ROBOT, METHOD, "smoke", cache_dir=str(tmp_path / "cache"), checkpoint_minutes=1e-6
    )


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "cosil.cli", *args]


def cli_train(out: Path, cache: Path) -> list[str]:
    return cli(
        "train", ROBOT, "--method", METHOD, *FLAGS, "--out", str(out), "--cache-dir", str(cache)
    )


def results(run_dir: Path) -> tuple[list, list, list[np.ndarray]]:
    designs = [json.loads(line) for line in (run_dir / "designs.jsonl").read_text().splitlines()]
    state = load_state(run_dir)
    return (
        [d["score"] for d in designs],
        [d["design"] for d in designs],
        state["population"] + state["individual"] + state["sail"],
    )


def assert_same_results(a: Path, b: Path) -> None:
    scores_a, designs_a, params_a = results(a)
    scores_b, designs_b, params_b = results(b)
    assert scores_a == scores_b
    assert designs_a == designs_b
    assert all(np.array_equal(x, y) for x, y in zip(params_a, params_b, strict=True))
    metrics_a = (a / "metrics.csv").read_text().splitlines()
    metrics_b = (b / "metrics.csv").read_text().splitlines()
    assert len(metrics_a) == len(metrics_b)
    strip = [[line.rsplit(",", 1)[0]] for line in metrics_a]  # all but the wall time
    assert strip == [[line.rsplit(",", 1)[0]] for line in metrics_b]
    # the learning diagnostics continue exactly too (no wall time in them)
    assert (a / "diagnostics.csv").read_text() == (b / "diagnostics.csv").read_text()


def metric_rows(run_dir: Path) -> int:
    path = run_dir / "metrics.csv"
    return max(0, len(path.read_text().splitlines()) - 1) if path.exists() else 0


def train_until(run_dir: Path, cache: Path, watched: Path, rows: int) -> subprocess.Popen:
    """``cosil train`` in a child process, returned once ``watched`` has ``rows`` episodes."""
    proc = subprocess.Popen(
        cli_train(run_dir, cache), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    while metric_rows(watched) < rows and proc.poll() is None:
        time.sleep(0.01)
    return proc


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    # A fresh process, as the runs compared with it: in a process where earlier tests compiled
    # the same functions, the last bits of a surrogate value can differ, and periodic PSO
    # amplifies them into another design.
    tmp = tmp_path_factory.mktemp("reference")
    subprocess.run(cli_train(tmp / "run", tmp / "cache"), check=True, capture_output=True)
    return tmp / "run"


def kill_when(cmd: list[str], run_dir: Path, ready, timeout: float = 300) -> bool:
    """Start ``cmd``; SIGKILL it once ``ready(run_dir)``. False if it finished first."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        if ready(run_dir):
            proc.kill()
            proc.wait()
            return True
        time.sleep(0.001)
    proc.wait(timeout=timeout)
    return False


@pytest.mark.slow
def test_sigkill_at_random_points_then_resume_is_bit_exact(reference, tmp_path):
    # Kills at polled points (the chosen points, checkpoint writes included, are made to fire
    # by the kill tests below).
    cache = reference.parent / "cache"
    run_dir = tmp_path / "run"
    rng = np.random.default_rng(0)
    late = int(rng.integers(4, metric_rows(reference) - 1))
    kill_points = [
        lambda d: metric_rows(d) >= 1,  # during the first design
        lambda d: metric_rows(d) >= late,  # a random later episode
    ]
    cmd = cli_train(run_dir, cache)
    killed = 0
    for ready in kill_points:
        killed += kill_when(cmd, run_dir, ready)
        cmd = cli("resume", str(run_dir))
    subprocess.run(cmd, check=True, capture_output=True)
    assert killed == 2
    assert (run_dir / "status").read_text().startswith("completed")
    assert_same_results(reference, run_dir)


@pytest.mark.slow
def test_sigterm_checkpoints_and_exits_cleanly_then_a_corrupt_newest_checkpoint_falls_back(
    reference, tmp_path
):
    cache = reference.parent / "cache"
    run_dir = tmp_path / "run"
    proc = train_until(run_dir, cache, run_dir, 4)
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 128 + signal.SIGTERM, out  # pre-empted, not finished
    assert f"stopped (SIGTERM); continue with cosil resume {run_dir}" in out
    assert "stopping on SIGTERM" in (run_dir / "log.txt").read_text()
    assert (run_dir / "status").read_text().startswith("stopped\n")
    rows = metric_rows(run_dir)
    assert rows < metric_rows(reference)

    checkpoints = sorted((run_dir / "checkpoints").glob("ckpt-*.cosil"))
    assert len(checkpoints) == 2  # the last two are kept
    newest = checkpoints[-1]
    data = bytearray(newest.read_bytes())
    data[len(data) // 2] ^= 0xFF
    newest.write_bytes(bytes(data))
    resume(run_dir, interactive=False)
    log = (run_dir / "log.txt").read_text()
    assert f"skipping checkpoint {newest.name}" in log
    assert (run_dir / "status").read_text().startswith("completed")
    assert_same_results(reference, run_dir)


def test_train_refuses_an_existing_run_and_resume_of_a_completed_run_says_so(reference, tmp_path):
    cache = reference.parent / "cache"
    before = (reference / "metrics.csv").read_text()
    refused = subprocess.run(cli_train(reference, cache), capture_output=True, text=True)
    assert refused.returncode != 0
    assert "cosil resume" in refused.stderr
    assert (reference / "metrics.csv").read_text() == before
    done = subprocess.run(cli("resume", str(reference)), capture_output=True, text=True)
    assert done.returncode == 0
    assert "already complete" in done.stdout
    assert (reference / "metrics.csv").read_text() == before


def test_unwritable_output_fails_before_any_work(tmp_path):
    """The installed command (not only the in-process CLI): exit 2, one message, nothing made
    (not even the --cache-dir it was given)."""
    target = tmp_path / "file"
    target.write_text("not a directory")
    result = subprocess.run(
        cli_train(target / "run", tmp_path / "cache"),
        capture_output=True,
        text=True,
        env={**os.environ, "CI": "true"},
    )
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.startswith(f"cosil: error: --out {target / 'run'}")
    assert "Traceback" not in result.stderr and "episode" not in result.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["file"]


# ------------------------------------------------------------- kills that are made to fire

#: Run in the child instead of ``python -m cosil.cli``: it patches one point of the code to
#: write the marker file and hang there, so the parent's SIGKILL lands exactly at that point.
#: COSIL_KILL_AT: ``expert`` (mid-episode of the expert's training), ``bootstrap`` (mid-episode
#: of the shared bootstrap run) or ``checkpoint`` (a checkpoint of the run directory written to
#: its temporary file, fsynced, not yet renamed); COSIL_KILL_N: at which episode/checkpoint.
KILL_CHILD = r"""
import os, sys, time
from pathlib import Path

at, n = os.environ["COSIL_KILL_AT"], int(os.environ["COSIL_KILL_N"])
marker = Path(os.environ["COSIL_KILL_MARKER"])


def hang(what):
    marker.write_text(what)
    time.sleep(600)
    os._exit(3)  # the parent kills long before


class HangingEnv:  # hangs in the middle of an episode, at its 10th step
    def __init__(self, env):
        self._env, self._steps = env, 0

    def __getattr__(self, name):
        return getattr(self._env, name)

    def step(self, action):
        self._steps += 1
        if self._steps == 10:
            hang(f"{at} episode {n} step 10")
        return self._env.step(action)


if at in ("expert", "bootstrap"):
    import cosil.coadapt.expert as expert_module
    import cosil.coadapt.loop as loop_module

    module = expert_module if at == "expert" else loop_module
    real_episode, calls = module.train_episode, [0]

    def train_episode(env, learner, *args, **kwargs):
        if at == "expert" or learner.config.schedule.designs == 0:  # the bootstrap run: no designs
            calls[0] += 1
            if calls[0] == n:
                env = HangingEnv(env)
        return real_episode(env, learner, *args, **kwargs)

    module.train_episode = train_episode
else:
    import cosil.runs.atomic as atomic

    checkpoints, renames = Path(os.environ["COSIL_KILL_DIR"]).resolve() / "checkpoints", [0]

    class Os:  # atomic's view of os, with the rename of a run checkpoint intercepted
        def __getattr__(self, name):
            return getattr(os, name)

        @staticmethod
        def replace(src, dst, *, src_dir_fd=None, dst_dir_fd=None):
            # renames inside a held directory name it by its descriptor
            held = dst_dir_fd is not None
            where = Path(os.readlink(f"/proc/self/fd/{dst_dir_fd}")) if held else Path(dst)
            where = where if held else where.resolve().parent
            if where == checkpoints:
                renames[0] += 1
                if renames[0] == n:
                    hang(f"{where / Path(src).name} -> {where / Path(dst).name}")
            return os.replace(src, dst, src_dir_fd=src_dir_fd, dst_dir_fd=dst_dir_fd)

    atomic.os = Os()

from cosil.cli import main

sys.exit(main(sys.argv[1:]))
"""


def kill_at(point: str, n: int, run_dir: Path, cache: Path, tmp_path: Path) -> str:
    """Train in a child that hangs at ``point``; SIGKILL it there. Returns the marker text."""
    marker = tmp_path / f"killed-{point}"
    env = {
        **os.environ,
        "COSIL_KILL_AT": point,
        "COSIL_KILL_N": str(n),
        "COSIL_KILL_MARKER": str(marker),
        "COSIL_KILL_DIR": str(run_dir),
    }
    args = ["train", ROBOT, "--method", METHOD, *FLAGS, "--out", str(run_dir)]
    proc = subprocess.Popen(
        [sys.executable, "-c", KILL_CHILD, *args, "--cache-dir", str(cache)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    try:
        while not marker.exists() and proc.poll() is None:
            time.sleep(0.01)
        assert marker.exists(), f"never reached {point}:\n{proc.communicate()[0].decode()}"
        proc.kill()
    finally:
        proc.kill()
        proc.communicate(timeout=120)
    assert proc.returncode == -signal.SIGKILL  # killed there, not exited
    return marker.read_text()


def resume_and_compare(reference: Path, run_dir: Path) -> None:
    resume(run_dir, interactive=False)
    assert (run_dir / "status").read_text().startswith("completed")
    assert_same_results(reference, run_dir)


@pytest.mark.slow
def test_sigkill_during_the_expert_training_then_resume(reference, tmp_path):
    cache, run_dir = tmp_path / "cache", tmp_path / "run"
    kill_at("expert", 2, run_dir, cache, tmp_path)  # the expert's second episode
    cfg = make_config(ROBOT, METHOD, "smoke", cache_dir=str(cache), checkpoint_minutes=1e-6)
    assert not expert_cache_path(cfg).exists()  # no half-trained expert was cached
    assert (bootstrap_dir(cfg) / "status").read_text().startswith("completed")
    # The run had adopted the bootstrap (3 episodes, a checkpoint); the expert comes next.
    assert metric_rows(run_dir) == 3 and list((run_dir / "checkpoints").glob("ckpt-*.cosil"))
    resume_and_compare(reference, run_dir)
    assert expert_cache_path(cfg).exists()


@pytest.mark.slow
def test_sigkill_during_the_shared_bootstrap_run_then_resume(reference, tmp_path):
    cache, run_dir = tmp_path / "cache", tmp_path / "run"
    kill_at("bootstrap", 2, run_dir, cache, tmp_path)  # its second episode
    cfg = make_config(ROBOT, METHOD, "smoke", cache_dir=str(cache), checkpoint_minutes=1e-6)
    boot = bootstrap_dir(cfg)
    assert (boot / "status").read_text().startswith("running")
    assert metric_rows(boot) == 1  # killed inside the second episode, after a checkpoint
    assert list((boot / "checkpoints").glob("ckpt-*.cosil"))
    assert not expert_cache_path(cfg).exists()  # the expert comes after the bootstrap
    resume_and_compare(reference, run_dir)
    assert (boot / "status").read_text().startswith("completed")


@pytest.mark.slow
def test_sigkill_inside_a_checkpoint_write_then_resume(reference, tmp_path):
    cache, run_dir = tmp_path / "cache", tmp_path / "run"
    # The 6th checkpoint of the run: at the end of its first own design (episode 6), after
    # the new rows of P went to their chunk files, which no checkpoint references yet.
    what = kill_at("checkpoint", 6, run_dir, cache, tmp_path)
    src, dst = (Path(p) for p in what.split(" -> "))
    assert src.name.endswith(TMP_SUFFIX) and dst.parent == run_dir / "checkpoints"
    assert dst.name == "ckpt-000006.cosil" and not dst.exists()
    verify(src)  # the temporary file was complete: only the rename was missing
    resume_and_compare(reference, run_dir)
    assert not src.exists()


def test_diagnostics_and_surrogate_terms_are_written_per_episode_and_design(reference):
    """diagnostics.csv: a row per episode; the imitation stream reported only where the run
    imitated; D's returns as the run's demonstrations; each optimised design's Eq. 14 terms
    add up to the value the optimiser found."""
    import csv

    from cosil.coadapt.diagnostics import DIAGNOSTIC_FIELDS

    with open(reference / "diagnostics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0].keys()) == DIAGNOSTIC_FIELDS
    assert len(rows) == metric_rows(reference)
    cfg = config(reference.parent)
    bootstrap_rows = cfg.schedule.bootstrap_designs * cfg.schedule.episodes_per_design
    trained = [r for r in rows if float(r["online_updates"] or 0) > 0]
    assert trained and all(r["online_q_rl"] and r["online_alpha"] for r in trained)
    assert all(not r["online_q_il"] for r in rows[:bootstrap_rows])  # plain SAC there
    imitating = [r for r in rows[bootstrap_rows:] if float(r["online_updates"] or 0) > 0]
    assert imitating and all(r["online_q_il"] and r["online_sail_gp"] for r in imitating)
    assert all(r["pop_q_il"] for r in rows[bootstrap_rows:])
    state = load_state(reference)
    last = rows[-1]
    assert float(last["demo_return_mean"]) == pytest.approx(np.mean(state["demos"]["returns"]))
    assert float(last["demo_return_min"]) <= float(last["demo_return_max"])
    assert float(last["demo_replaced_total"]) == state["demo_replacements"]
    designs = [json.loads(line) for line in (reference / "designs.jsonl").read_text().splitlines()]
    optimised = [d for d in designs if d["phase"] == "optimised"]
    assert optimised
    for d in optimised:
        split = d["surrogate"]
        assert split["omega_opt"] == cfg.design.omega_opt
        total = split["rl_term"] + split["il_term"]
        assert total == pytest.approx(d["optimiser"]["value"], rel=1e-3, abs=1e-3)
        assert split["rl_term_swarm_std"] >= 0 and split["il_term_swarm_std"] >= 0
    expert = json.loads((reference / "expert.json").read_text())
    assert len(expert["training_returns"]) == cfg.imitation.expert_episodes


@pytest.mark.slow
def test_sigterm_during_the_shared_bootstrap_stops_the_run_too(reference, tmp_path):
    """The bootstrap checkpoints and stops; the run stops with it (it used to resume the
    bootstrap at once and train on past the signal), and a resume finishes it identically."""
    cache, run_dir = tmp_path / "cache", tmp_path / "run"
    boot = bootstrap_dir(config(tmp_path))
    proc = train_until(run_dir, cache, boot, 1)
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 128 + signal.SIGTERM, out
    assert f"while training the shared bootstrap; continue with cosil resume {run_dir}" in out
    assert (boot / "status").read_text().startswith("stopped\n")
    assert (run_dir / "status").read_text().startswith("stopped\n")
    assert metric_rows(run_dir) == 0  # nothing adopted from an unfinished bootstrap
    heading = f"the shared bootstrap (every method of this seed adopts it) in {boot}: halfcheetah"
    assert heading in (boot / "log.txt").read_text()  # the log says what trains, and where
    resume_and_compare(reference, run_dir)
    assert (
        f"run in {run_dir}: halfcheetah cosil seed 0, 3 designs, from episode "
        in (run_dir / "log.txt").read_text()
    )


@pytest.mark.slow
def test_a_second_ctrl_c_aborts_in_one_line_and_the_run_resumes_identically(reference, tmp_path):
    cache, run_dir = tmp_path / "cache", tmp_path / "run"
    proc = train_until(run_dir, cache, run_dir, 4)
    proc.send_signal(signal.SIGINT)
    seen = []
    for line in proc.stdout:  # the first one handled (its notice printed) ...
        seen.append(line)
        if "SIGINT received" in line:
            break
    proc.send_signal(signal.SIGINT)  # ... then the second: abort now
    rest, _ = proc.communicate(timeout=300)
    out = "".join(seen) + rest
    assert proc.returncode == 128 + signal.SIGINT, out
    assert "Traceback" not in out, out
    assert out.rstrip().endswith(f"cosil: aborted; continue with cosil resume {run_dir}"), out
    assert (run_dir / "status").read_text().startswith("stopped\n")  # not failed
    resume_and_compare(reference, run_dir)
