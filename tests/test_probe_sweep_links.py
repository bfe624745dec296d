"""Probes of a sweep directory an attacker or an unlucky user prepared: links planted where
the sweep writes (its lock, its job logs, a run directory) are refused and their targets are
left as they were; ``cosil resume`` refuses a run directory that is a link, as ``train`` does."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosil.cli import main as cli_main
from cosil.runs.atomic import RunDirError
from cosil.runs.rundir import RunDir
from cosil.sweep.jobs import Job
from cosil.sweep.lock import SweepLock
from cosil.sweep.rundirs import clear_unstarted, run_dir_state
from cosil.sweep.spawn import spawn

PRECIOUS = "precious data\n"


def victim(tmp_path: Path) -> Path:
    target = tmp_path / "victim.txt"
    target.write_text(PRECIOUS)
    return target


def test_a_lock_that_is_a_link_is_refused_and_its_target_untouched(tmp_path) -> None:
    target = victim(tmp_path)
    (tmp_path / "sweep" / ".sweep").mkdir(parents=True)
    (tmp_path / "sweep" / ".sweep" / "lock").symlink_to(target)
    with pytest.raises(RunDirError, match="symbolic link"), SweepLock(tmp_path / "sweep"):
        pass
    assert target.read_text() == PRECIOUS


def test_a_sweep_dir_that_is_a_link_is_refused(tmp_path) -> None:
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "sweep").mkdir()
    (tmp_path / "sweep" / ".sweep").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(RunDirError, match="symbolic link"), SweepLock(tmp_path / "sweep"):
        pass
    assert list((tmp_path / "elsewhere").iterdir()) == []


def test_a_job_log_that_is_a_link_is_refused_and_its_target_untouched(tmp_path) -> None:
    target = victim(tmp_path)
    logs = tmp_path / "sweep" / ".sweep" / "logs"
    logs.mkdir(parents=True)
    (logs / "run.1.log").symlink_to(target)
    job = Job("run", "run", 1, {}, str(logs / "run.1.log"), str(tmp_path / "result.json"))
    with pytest.raises(RunDirError, match="symbolic link"):
        spawn(job)
    assert target.read_text() == PRECIOUS


def test_a_run_directory_that_is_a_link_is_refused_never_cleaned(tmp_path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "status").write_text(PRECIOUS)  # what an unstarted run directory holds
    (tmp_path / "sweep").mkdir()
    link = tmp_path / "sweep" / "halfcheetah-cosil-s0"
    link.symlink_to(elsewhere)
    with pytest.raises(RunDirError, match="symbolic link"):
        run_dir_state(link)
    with pytest.raises(RunDirError, match="symbolic link"):
        clear_unstarted(link)
    assert (elsewhere / "status").read_text() == PRECIOUS


def test_resume_refuses_a_run_directory_that_is_a_link(tmp_path, capsys) -> None:
    # A config resume would refuse anyway: followed through the link, it fails fast, elsewhere.
    run = RunDir.create(tmp_path / "run", {"robot": "no-such-robot"})
    run.release()
    (tmp_path / "link").symlink_to(tmp_path / "run")
    before = (tmp_path / "run" / "status").read_text()
    assert cli_main(["resume", str(tmp_path / "link")]) == 2
    err = capsys.readouterr().err
    assert "symbolic link" in err and "Traceback" not in err
    assert (tmp_path / "run" / "status").read_text() == before
