"""Run directories shared between people: no writes through symlinks, one writer at a time."""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosil.runs.atomic import RunDirError
from cosil.runs.metrics import DesignLog, EpisodeLog
from cosil.runs.rundir import RunDir
from cosil.runs.runlog import close_run_logger, setup_run_logger

CONFIG = {"robot": "halfcheetah", "seed": 0}


def victim(tmp_path: Path) -> Path:
    target = tmp_path / "bashrc"
    target.write_text("original\n")
    return target


@pytest.mark.parametrize("name", ["log.txt", "metrics.csv", "designs.jsonl"])
def test_a_symlinked_run_file_is_refused_and_its_target_untouched(tmp_path, name) -> None:
    run = RunDir.create(tmp_path / "run", CONFIG)
    run.release()
    target = victim(tmp_path)
    (run.path / name).symlink_to(target)
    with pytest.raises(RunDirError, match="symbolic link"):
        RunDir.open(run.path, writer=True)
    # Each writer refuses the link by itself too (not only through RunDir.open).
    with pytest.raises(RunDirError, match="symbolic link"):
        if name == "log.txt":
            setup_run_logger(run.path / name, console=False).info("echo pwned")
        elif name == "metrics.csv":
            EpisodeLog(run.path / name)
        else:
            DesignLog(run.path / name)
    close_run_logger()
    assert target.read_text() == "original\n"


def test_a_symlinked_lock_file_is_not_truncated(tmp_path) -> None:
    run = RunDir.create(tmp_path / "run", CONFIG)
    run.release()
    target = victim(tmp_path)
    (run.path / ".lock").unlink()
    (run.path / ".lock").symlink_to(target)
    with pytest.raises(RunDirError, match="symbolic link"):
        RunDir.open(run.path, writer=True)
    assert target.read_text() == "original\n"


def test_log_lines_cannot_be_forged_by_untrusted_text(tmp_path) -> None:
    logger = setup_run_logger(tmp_path / "log.txt", console=False)
    logger.info("module x\nrm -rf ~ \x1b[2J")
    close_run_logger(logger)
    lines = (tmp_path / "log.txt").read_text().splitlines()
    assert len(lines) == 1 and lines[0].endswith("module x\\nrm -rf ~ \\x1b[2J")


def test_a_second_writer_fails_at_once_naming_the_holder(tmp_path) -> None:
    run = RunDir.create(tmp_path / "run", CONFIG)
    code = (
        "import sys; from cosil.runs.rundir import RunDir\n"
        "try:\n    RunDir.open(sys.argv[1], writer=True)\n"
        "except Exception as e:\n    print(e); sys.exit(3)\n"
    )
    other = subprocess.run(
        [sys.executable, "-c", code, str(run.path)], capture_output=True, text=True, timeout=60
    )
    assert other.returncode == 3
    assert f"PID {os.getpid()}" in other.stdout and str(run.path) in other.stdout
    RunDir.open(run.path)  # readers (report, video) are never blocked
    run.release()
    RunDir.open(run.path, writer=True).release()  # free again once released


def _create(path: str, barrier, results) -> None:
    barrier.wait()
    try:
        RunDir.create(path, CONFIG)
        results.put("created")
    except RunDirError as exc:
        results.put(str(exc))


def test_concurrent_creation_of_one_run_directory_has_exactly_one_winner(tmp_path) -> None:
    ctx = mp.get_context("spawn")
    barrier, results = ctx.Barrier(4), ctx.Queue()
    procs = [
        ctx.Process(target=_create, args=(str(tmp_path / "run"), barrier, results))
        for _ in range(4)
    ]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    outcomes = [results.get(timeout=5) for _ in procs]
    assert outcomes.count("created") == 1, outcomes
    assert all("another cosil process" in o or "not empty" in o for o in outcomes if o != "created")


def test_out_that_is_a_file_is_a_clear_error(tmp_path) -> None:
    out = tmp_path / "file"
    out.write_text("x")
    with pytest.raises(RunDirError, match="not a directory") as err:
        RunDir.create(out, CONFIG)
    assert "cosil resume" not in str(err.value)
    logging.getLogger("cosil").handlers.clear()


def test_checkpoint_choice_falls_back_when_a_needed_chunk_is_missing(tmp_path) -> None:
    import numpy as np

    from cosil.runs.checkpoint import CheckpointError
    from cosil.runs.checkpoints import CheckpointManager
    from cosil.runs.chunks import ChunkedArrayStore

    store = ChunkedArrayStore(tmp_path / "P")
    manager = CheckpointManager(tmp_path)
    for step in (1, 2):
        manifest = store.append({"x": np.full((3, 2), step, np.float32)})
        manager.save(step, {"step": step}, meta={"p_manifest": manifest})
    (tmp_path / "P" / "chunk-000001.cosil").unlink()  # only the newest checkpoint needs it

    def chunks_present(step, tree, meta) -> None:
        ChunkedArrayStore(tmp_path / "P", meta["p_manifest"]).verify()

    step, tree = manager.load_latest(accept=chunks_present)
    assert (step, tree) == (1, {"step": 1})
    ((path, why),) = manager.rejected
    assert path.name == "ckpt-000002.cosil" and "chunk-000001.cosil" in why and "missing" in why
    # verify(start) checks only the chunks holding rows >= start (what resume will load).
    ChunkedArrayStore(tmp_path / "P", store.manifest()).verify(start=6)  # past every chunk
    with pytest.raises(CheckpointError, match="chunk-000001"):
        ChunkedArrayStore(tmp_path / "P", store.manifest()).verify(start=2)


def test_a_manifest_cannot_point_outside_its_directory(tmp_path) -> None:
    from cosil.runs.chunks import ChunkedArrayStore

    manifest = {
        "format": 1,
        "n_rows": 1,
        "columns": None,
        "chunks": [{"file": "../../etc/passwd", "rows": 1, "sha256": "0" * 64}],
    }
    with pytest.raises(ValueError, match="not a chunk name"):
        ChunkedArrayStore(tmp_path / "P", manifest)


def test_a_hard_linked_copy_of_a_run_is_refused_and_the_original_untouched(tmp_path) -> None:
    """``cp -al`` snapshots share inodes: appending to the copy would write the original."""
    original = RunDir.create(tmp_path / "run", CONFIG)
    EpisodeLog(original.metrics_path).close()
    original.release()
    copy = tmp_path / "copy"
    copy.mkdir()
    for p in original.path.iterdir():
        if p.is_file():
            os.link(p, copy / p.name)
    before = original.metrics_path.read_bytes()
    with pytest.raises(RunDirError, match="hard link"):
        EpisodeLog(copy / "metrics.csv")
    assert original.metrics_path.read_bytes() == before


def test_a_failed_writer_open_releases_its_lock(tmp_path) -> None:
    run = RunDir.create(tmp_path / "run", CONFIG)
    run.release()
    (run.path / ".write-test").mkdir()  # makes the writability probe fail
    with pytest.raises(RunDirError):
        RunDir.open(run.path, writer=True)
    (run.path / ".write-test").rmdir()
    RunDir.open(run.path, writer=True).release()  # not locked by the failed attempt


def test_a_fifo_under_a_checkpoint_name_is_skipped_not_waited_on(tmp_path) -> None:
    from cosil.runs.checkpoints import CheckpointManager

    manager = CheckpointManager(tmp_path)
    manager.save(1, {"step": 1})
    os.mkfifo(manager.path_for(2))  # a newer "checkpoint" that would block open() forever
    with pytest.warns(RuntimeWarning, match="not a regular file"):
        assert manager.load_latest() == (1, {"step": 1})


def test_writer_pid_reads_who_holds_the_run_lock_without_taking_it(tmp_path):
    from cosil.runs.rundir import WriterLock, writer_pid

    assert writer_pid(tmp_path / "missing") is None
    lock = WriterLock(tmp_path)
    assert writer_pid(tmp_path) == os.getpid()
    lock.release()
    assert writer_pid(tmp_path) is None  # the lock file stays; nobody holds it
    WriterLock(tmp_path).release()  # asking took nothing: a writer still gets the lock
