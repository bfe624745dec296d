"""A SIGTERM while a run is prepared (its directory already says ``running``, its loop not
started) stops it as one in the loop does: ``stopped``, the notice, exit 143; resume finishes it.

Each run is a ``cosil`` process that sends itself the signal at a chosen point (a hook wrapped
around one of cosil's steps), so the timing is exact, not a race with a sleep."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from cosil.coadapt.presets import make_config
from cosil.runs.lifecycle import prepare_shared

ROBOT, METHOD = "halfcheetah", "coadapt"

# Runs `cosil ARGS...` with Session.METHOD wrapped: SIGTERM to itself once it has returned.
HOOKED = """
import os, signal, sys
from cosil.runs.session import Session

name = sys.argv[1]
original = getattr(Session, name)

def hooked(self, *args, **kwargs):
    result = original(self, *args, **kwargs)
    if not getattr(Session, "_signalled", False):
        Session._signalled = True
        os.kill(os.getpid(), signal.SIGTERM)
    return result

setattr(Session, name, hooked)
from cosil.cli import main
sys.exit(main(sys.argv[2:]))
"""


def hooked_cosil(hook: str, *args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", HOOKED, hook, *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def train_args(out: Path, cache: Path) -> list[str]:
    return ["train", ROBOT, "--method", METHOD, "--preset", "smoke"] + [
        "--out", str(out), "--cache-dir", str(cache),
    ]  # fmt: skip


def status(run: Path) -> list[str]:
    return (run / "status").read_text().splitlines()


@pytest.mark.slow
def test_a_sigterm_while_the_run_adopts_the_shared_bootstrap_stops_it(tmp_path) -> None:
    """The probe's case: the signal right after the adopted bootstrap's checkpoint (the log's
    ``checkpoint at episode N``), before the run's loop: it used to die at once, `running`."""
    cache, run = tmp_path / "cache", tmp_path / "run"
    prepare_shared(make_config(ROBOT, METHOD, "smoke", cache_dir=str(cache)))  # to adopt
    done = hooked_cosil("adopt_bootstrap", *train_args(run, cache))
    assert done.returncode == 143, done.stderr
    assert "SIGTERM received" in done.stderr
    assert f"stopped (SIGTERM); continue with cosil resume {run}" in done.stderr
    assert status(run)[0] == "stopped" and "continue with cosil resume" in status(run)[1]
    assert "checkpoint at episode" in (run / "log.txt").read_text()
    resumed = subprocess.run(
        [sys.executable, "-m", "cosil.cli", "resume", str(run)], capture_output=True, text=True
    )
    assert resumed.returncode == 0, resumed.stderr
    assert status(run)[0] == "completed"


def test_a_sigterm_before_the_shared_bootstrap_has_begun_stops_both_runs(tmp_path) -> None:
    """The signal as the bootstrap's session is made (both directories say running, no
    handler was installed yet): both are stopped, with nothing trained."""
    cache, run = tmp_path / "cache", tmp_path / "run"
    done = hooked_cosil("__init__", *train_args(run, cache))
    assert done.returncode == 143, done.stderr
    assert "SIGTERM received" in done.stderr
    assert "while training the shared bootstrap; continue with cosil resume" in done.stderr
    assert status(run)[0] == "stopped"
    (boot,) = [p for p in (cache / "bootstrap").iterdir() if p.is_dir()]
    assert status(boot)[0] == "stopped"
    assert rows(boot / "metrics.csv") == 0 and rows(run / "metrics.csv") == 0


def rows(table: Path) -> int:
    return max(0, len(table.read_text().splitlines()) - 1) if table.is_file() else 0
