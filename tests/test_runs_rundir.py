"""Run directory, metrics tables, TensorBoard wrapper, run log and progress display."""

from __future__ import annotations

import dataclasses
import errno
import io
import json
import logging
import os
import re
import struct
from pathlib import Path

import pytest

import cosil
from cosil.runs import atomic, metrics
from cosil.runs.atomic import RunDirError
from cosil.runs.metrics import EPISODE_FIELDS, DesignLog, EpisodeLog, TBWriter
from cosil.runs.progress import RunProgress, format_duration, is_interactive
from cosil.runs.rundir import RunDir
from cosil.runs.runlog import close_run_logger, setup_run_logger


def _row(i: int, **kw) -> dict:
    return {
        "design_id": i // 3,
        "episode": i,
        "env_return": 10.0 * i + 0.1,
        "il_return": None if i == 0 else i / 3,
        "episode_length": 1000,
        "unstable": i == 2,
        "wall_time": 1000.0 + i,
        **kw,
    }


# -- run directory -----------------------------------------------------------------------------


def test_create_writes_layout_and_config(tmp_path: Path) -> None:
    @dataclasses.dataclass
    class Cfg:
        env: str = "halfcheetah"
        episodes: int = 1000
        lr: float = 3e-4

    run = RunDir.create(tmp_path / "run", Cfg())
    assert run.config == {"env": "halfcheetah", "episodes": 1000, "lr": 3e-4}
    assert "\n  " in run.config_path.read_text()  # pretty: readable by people
    meta = run.meta
    assert meta["cosil_version"] == cosil.__version__
    assert {"git", "python", "hostname", "start_time", "versions"} <= set(meta)
    assert "commit" in meta["git"]
    assert run.status == "running"
    for d in ("tb", "checkpoints", "buffers"):
        assert (run.path / d).is_dir()
    assert [p.name for p in run.path.glob(".*")] == [".lock"]  # no probe or temp file left


def test_create_refuses_non_empty_dir(tmp_path: Path) -> None:
    RunDir.create(tmp_path / "run", {"a": 1})
    with pytest.raises(RunDirError, match="cosil resume") as info:
        RunDir.create(tmp_path / "run", {"a": 2})
    assert str(tmp_path / "run") in str(info.value)
    assert RunDir(tmp_path / "run").config == {"a": 1}
    empty = tmp_path / "empty"
    empty.mkdir()
    assert RunDir.create(empty, {"a": 3}).config == {"a": 3}


def test_create_rejects_bad_config(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="JSON"):
        RunDir.create(tmp_path / "r1", {"f": object()})
    with pytest.raises(ValueError, match="mapping"):
        RunDir.create(tmp_path / "r2", [1, 2])


def test_unwritable_run_dir_is_reported_up_front(tmp_path: Path, monkeypatch) -> None:
    def denied(*a, **k):
        raise OSError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(atomic.tempfile, "mkstemp", denied)
    with pytest.raises(RunDirError, match="not writable.*permission denied") as info:
        RunDir.create(tmp_path / "run", {"a": 1})
    assert str(tmp_path / "run") in str(info.value)


def test_open_and_status_transitions(tmp_path: Path) -> None:
    with pytest.raises(RunDirError, match="not a cosil run"):
        RunDir.open(tmp_path)
    run = RunDir.create(tmp_path / "run", {"a": 1})
    run.set_status("failed", "OSError:\n disk full")
    assert run.status == "failed"
    assert len(run.status_path.read_text().splitlines()) == 2  # detail kept on one line
    again = RunDir.open(tmp_path / "run")
    again.record_resume(from_step=40)
    assert again.status == "running"
    assert again.meta["resumes"][0]["from_step"] == 40
    again.set_status("completed")
    assert RunDir.open(tmp_path / "run").status == "completed"
    with pytest.raises(ValueError, match="status"):
        run.set_status("done")


# -- metrics tables ----------------------------------------------------------------------------


def test_episode_log_appends_and_truncates_on_resume(tmp_path: Path) -> None:
    path = tmp_path / "metrics.csv"
    with EpisodeLog(path) as log:
        for i in range(5):
            log.append(_row(i))
        assert log.n_rows == 5
    text = path.read_text().splitlines()
    assert text[0] == ",".join(EPISODE_FIELDS)
    assert text[1] == "0,0,0.1,,1000,0,1000.0" and text[3].split(",")[5] == "1"
    # Resume from a checkpoint that had seen 3 episodes: rows 3 and 4 are from after it.
    log = EpisodeLog(path)
    assert log.n_rows == 5
    log.truncate_to(3)
    log.append(_row(3, env_return=-1.5))
    rows = log.rows()
    assert [r["episode"] for r in rows] == ["0", "1", "2", "3"]
    assert rows[3]["env_return"] == "-1.5"
    log.close()
    assert EpisodeLog(path).n_rows == 4  # header written once
    assert path.read_text().count("design_id") == 1
    with pytest.raises(ValueError, match="n_rows"):
        EpisodeLog(path).truncate_to(9)


def test_episode_log_validates_fields_and_header(tmp_path: Path) -> None:
    log = EpisodeLog(tmp_path / "m.csv")
    with pytest.raises(ValueError, match="missing fields.*episode_length"):
        log.append(design_id=0, episode=0, env_return=1.0, il_return=0.0, unstable=False)
    with pytest.raises(ValueError, match="unknown fields.*bogus"):
        log.append(_row(0, bogus=1))
    assert log.n_rows == 0
    (tmp_path / "other.csv").write_text("x,y\n1,2\n")
    with pytest.raises(RunDirError, match="header"):
        EpisodeLog(tmp_path / "other.csv")


def test_torn_last_line_is_dropped(tmp_path: Path) -> None:
    path = tmp_path / "metrics.csv"
    with EpisodeLog(path) as log:
        log.append(_row(0))
        log.append(_row(1))
    with open(path, "ab") as f:
        f.write(b"0,2,20.1,0.6")  # crash mid-row
    with pytest.warns(RuntimeWarning, match="torn"):
        log = EpisodeLog(path)
    assert log.n_rows == 2
    log.append(_row(2))
    assert [r["episode"] for r in log.rows()] == ["0", "1", "2"]


def test_failed_append_leaves_whole_rows(tmp_path: Path, monkeypatch) -> None:
    log = EpisodeLog(tmp_path / "m.csv")
    log.append(_row(0))

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(metrics.os, "fsync", full)
    with pytest.raises(RunDirError, match="disk full"):
        log.append(_row(1))
    monkeypatch.undo()
    assert log.n_rows == 1 and len(log.rows()) == 1


def test_design_log_round_trip_and_truncate(tmp_path: Path) -> None:
    import numpy as np

    path = tmp_path / "designs.jsonl"
    log = DesignLog(path)
    for d in range(3):
        log.append(
            d,
            np.array([0.5, 1.0 + d], np.float32),
            score=np.float64(d * 2.0),
            episodes=100,
            optimiser={"best_cost": -d, "iters": np.int64(250)},
        )
    log.truncate_to(2)
    log.close()
    recs = DesignLog(path).records()
    assert [r["design_id"] for r in recs] == [0, 1]
    assert recs[1] == {
        "design_id": 1,
        "design": [0.5, 2.0],
        "score": 2.0,
        "episodes": 100,
        "optimiser": {"best_cost": -1, "iters": 250},
    }
    with pytest.raises(ValueError, match="score"):
        DesignLog(path).append(9, [1.0], float("nan"), 1)


def tb_scalars(path: Path) -> list[tuple[str, int, float]]:
    """(tag, step, value) of every scalar in a TensorBoard event file (TFRecord framing: a
    length, its CRC, the record, its CRC)."""
    from tensorboardX.proto.event_pb2 import Event

    data, out, at = path.read_bytes(), [], 0
    while at < len(data):
        (n,) = struct.unpack_from("<Q", data, at)
        event = Event.FromString(data[at + 12 : at + 12 + n])
        at += 12 + n + 4
        out += [(v.tag, event.step, v.simple_value) for v in event.summary.value]
    return out


def test_tb_writer_writes_events_and_survives_failure(tmp_path: Path, monkeypatch) -> None:
    with TBWriter(tmp_path / "tb") as tb:
        assert tb.enabled
        tb.scalars({"return/env": 1.5, "return/il": None}, step=1)
    (events,) = (tmp_path / "tb").glob("events.out.tfevents.*")
    assert tb_scalars(events) == [("return/env", 1, 1.5)]  # a None is not logged

    tb = TBWriter(tmp_path / "tb2")

    def broken(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(tb._writer, "add_scalar", broken)
    with pytest.warns(RuntimeWarning, match="TensorBoard logging disabled") as rec:
        tb.scalar("x", 1.0, 0)
        tb.scalar("x", 2.0, 1)  # no second warning, no exception
    assert len(rec) == 1 and not tb.enabled
    tb.close()

    import builtins

    real_import = builtins.__import__

    def no_tbx(name, *a, **k):
        if name.startswith("tensorboardX"):
            raise ImportError("No module named 'tensorboardX'")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_tbx)
    with pytest.warns(RuntimeWarning, match="tensorboardX"):
        tb = TBWriter(tmp_path / "tb3")
    tb.scalar("x", 1.0, 0)
    assert not tb.enabled


# -- run log and progress ----------------------------------------------------------------------


def test_run_logger_file_and_console_filter(tmp_path: Path, capsys) -> None:
    log_path = tmp_path / "log.txt"
    logger = setup_run_logger(log_path, name="cosil.test")
    try:
        logger.info("hello file and console")
        p = RunProgress(10, interactive=True, console=_console(io.StringIO()))
        p.log_episode(logger, "episode line file only")
        q = RunProgress(10, interactive=False)
        q.log_episode(logger, "episode line both")
        import warnings

        warnings.warn("captured warning", RuntimeWarning, stacklevel=1)
    finally:
        close_run_logger(logger)
    err = capsys.readouterr().err
    text = log_path.read_text()
    assert "hello file and console" in text and "hello file and console" in err
    assert "episode line file only" in text and "episode line file only" not in err
    assert "episode line both" in text and "episode line both" in err
    assert "captured warning" in text
    assert not logging.getLogger("cosil.test").handlers


def _console(buf: io.StringIO):
    from rich.console import Console

    return Console(file=buf, force_terminal=True, width=120)


def test_progress_interactive_draws_bar() -> None:
    buf = io.StringIO()
    t = [0.0]
    with RunProgress(
        100, interactive=True, console=_console(buf), completed=20, clock=lambda: t[0]
    ) as p:
        for e in range(10):
            t[0] += 2.0
            p.update(design=3, episode=e, ret=123.456)
    out = buf.getvalue()
    assert "design 3 ep 9" in out and "123.5" in out and "30/100" in out
    assert p.rate == pytest.approx(0.5)  # 10 episodes in 20 s, this session only
    assert p.eta_s == pytest.approx(140.0)
    assert "ETA 2m20s" in out


def test_progress_non_interactive_prints_nothing(capsys, monkeypatch) -> None:
    t = [0.0]
    with RunProgress(4, interactive=False, clock=lambda: t[0]) as p:
        t[0] = 10.0
        p.update(design=0, episode=0, ret=5.0)
        line = p.status_line()
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == ""
    assert line == "design 0 episode 0 [1/4] return 5.00 0.1 ep/s ETA 0m30s"
    monkeypatch.setenv("CI", "true")
    assert is_interactive(_console(io.StringIO())) is False
    monkeypatch.delenv("CI")
    assert is_interactive(_console(io.StringIO())) is True
    from rich.console import Console

    assert RunProgress(4, console=Console(file=io.StringIO())).interactive is False  # no TTY


def test_format_duration_and_validation() -> None:
    assert format_duration(None) == "-"
    assert format_duration(59.6) == "1m00s"
    assert format_duration(3 * 3600 + 4 * 60) == "3h04m"
    assert format_duration(2 * 86400 + 3600) == "2d01h00m"
    with pytest.raises(ValueError, match="total_episodes"):
        RunProgress(0)
    with pytest.raises(ValueError, match="completed"):
        RunProgress(5, completed=6)


def test_json_files_are_valid_json(tmp_path: Path) -> None:
    run = RunDir.create(tmp_path / "run", {"nested": {"x": [1, 2]}})
    for name in ("config.json", "meta.json"):
        json.loads((run.path / name).read_text())
    assert os.stat(run.config_path).st_mode & 0o777 == 0o644


# -- refusing, and opening to decide -----------------------------------------------------------


def test_messages_say_what_the_folder_holds_and_never_send_back_and_forth(tmp_path) -> None:
    missing = tmp_path / "missing"
    with pytest.raises(RunDirError, match="does not exist") as info:
        RunDir.open(missing, writer=True)
    assert "start a new run there instead" not in str(info.value) and not missing.exists()
    foreign = tmp_path / "notarun"
    foreign.mkdir()
    (foreign / "x").write_text("x")
    with pytest.raises(RunDirError, match="holds no config.json") as info:
        RunDir.open(foreign, writer=True)
    assert "empty or new directory" in str(info.value) and "cosil resume" not in str(info.value)
    with pytest.raises(RunDirError, match="holds no cosil run") as info:
        RunDir.check_new(foreign)
    assert "choose an empty or new --out" in str(info.value)
    assert "cosil resume" not in str(info.value)  # it would refuse it: not suggested
    RunDir.create(tmp_path / "run", {"a": 1}).release()
    with pytest.raises(RunDirError, match=re.escape(f"cosil resume {tmp_path / 'run'}")):
        RunDir.check_new(tmp_path / "run")  # only a folder with a config.json is resumable
    assert sorted(p.name for p in foreign.iterdir()) == ["x"]  # no lock left by the refusals


def test_an_out_that_cannot_be_created_is_refused_before_anything(tmp_path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(RunDirError, match="file is not a directory"):
        RunDir.check_new(tmp_path / "file" / "deep" / "run")
    assert RunDir.check_new(tmp_path / "new" / "deep" / "run") == tmp_path / "new" / "deep" / "run"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # checking created nothing


def test_opening_to_decide_changes_nothing_until_start_writing(tmp_path) -> None:
    run = RunDir.create(tmp_path / "run", {"a": 1})
    run.release()
    for d in ("tb", "checkpoints", "buffers"):
        (run.path / d).rmdir()
    run.path.joinpath(".lock").unlink()
    RunDir.open(run.path, writer=True).release()  # decided to change nothing
    assert sorted(p.name for p in run.path.iterdir()) == ["config.json", "meta.json", "status"]
    run.path.joinpath(".lock").write_text("4242\n")  # a copied run: its last writer's PID
    RunDir.open(run.path, writer=True).release()
    assert run.path.joinpath(".lock").read_text() == "4242\n"  # neither removed nor rewritten
    held = RunDir.open(run.path, writer=True)
    with pytest.raises(RunDirError, match=f"PID {os.getpid()}"):  # the holder, not 4242
        RunDir.open(run.path, writer=True)
    held.start_writing()  # folders made; a refusal now still leaves the last writer's PID
    assert run.path.joinpath(".lock").read_text() == "4242\n"
    held.record_resume(from_step=0)  # it runs: its PID is the one named
    held.release()
    assert run.path.joinpath(".lock").read_text() == f"{os.getpid()}\n"
    assert all((run.path / d).is_dir() for d in ("tb", "checkpoints", "buffers"))


def test_a_lock_removed_by_a_holder_that_changed_nothing_is_taken_anew(
    tmp_path, monkeypatch
) -> None:
    """B opened the lock file, then A (which had created it) gave up and removed it before B
    locked: B must not hold a lock on a file no longer named .lock, which a third writer would
    create afresh and lock too."""
    from cosil.runs import writerlock

    first = writerlock.WriterLock(tmp_path, announce=False)
    real_flock, calls = writerlock.fcntl.flock, []

    def flock(fd: int, op: int) -> None:
        calls.append(fd)
        if len(calls) == 1:
            first.release()  # A removes the file it created, between B's open and B's flock
        real_flock(fd, op)

    monkeypatch.setattr(writerlock.fcntl, "flock", flock)
    second = writerlock.WriterLock(tmp_path)
    monkeypatch.undo()
    assert len(calls) == 2  # B saw the name go and locked the new file
    info, named = os.fstat(second.fd), os.stat(tmp_path / ".lock")
    assert (info.st_ino, info.st_dev) == (named.st_ino, named.st_dev)
    with pytest.raises(RunDirError, match="another cosil process"):
        writerlock.WriterLock(tmp_path)
    second.release()
    assert (tmp_path / ".lock").read_text() == f"{os.getpid()}\n"  # announced: it stays


def test_record_resume_keeps_what_this_process_used_instead(tmp_path) -> None:
    run = RunDir.create(tmp_path / "run", {"a": 1})
    run.record_resume(from_step=3, extra={"cache_dir": "/here/cache"})
    assert run.meta["resumes"][-1]["cache_dir"] == "/here/cache"
    assert run.meta["resumes"][-1]["from_step"] == 3
