"""Resuming a run someone else may have touched: nothing it wrote is lost or silently reused.

Each test copies one finished smoke run (Co-Adaptation: no expert, so it is quick) and does to
it what a user, a crash or a colleague might: a second writer, corrupt checkpoints, a lost
buffer chunk, an edited config.json, a poisoned cache entry.
"""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosil.cli import main as cli_main
from cosil.coadapt.presets import make_config
from cosil.runs.cache import bootstrap_dir, expert_cache_path
from cosil.runs.checkpoint import read_meta
from cosil.runs.lifecycle import prepare_bootstrap, prepare_shared, resume, train
from cosil.runs.rundir import RunDir

COLUMNS = slice(0, 6)  # metrics.csv without the wall time


def smoke(cache: Path, **overrides):
    return make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(cache), **overrides)


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("finished")
    train(smoke(tmp / "cache"), tmp / "run", interactive=False)
    return tmp / "run"


@pytest.fixture
def run(finished: Path, tmp_path: Path) -> Path:
    """A copy of the finished run, marked as interrupted so that resume has work to do."""
    copy = tmp_path / "run"
    shutil.copytree(finished, copy, ignore=shutil.ignore_patterns(".lock"))
    RunDir(copy).set_status("running")
    return copy


def metrics(run_dir: Path) -> list[list[str]]:
    lines = (run_dir / "metrics.csv").read_text().splitlines()
    return [line.split(",")[COLUMNS] for line in lines]


def checkpoints(run_dir: Path) -> list[Path]:
    return sorted((run_dir / "checkpoints").glob("ckpt-*.cosil"))


def test_a_second_resume_fails_at_once_naming_the_holder(run: Path) -> None:
    held = RunDir.open(run, writer=True)
    try:
        other = subprocess.run(
            [sys.executable, "-m", "cosil.cli", "resume", str(run)],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        held.release()
    assert other.returncode == 2
    assert "another cosil process" in other.stderr and str(run) in other.stderr


def test_with_both_checkpoints_corrupt_resume_refuses_and_changes_nothing(run, capsys) -> None:
    for path in checkpoints(run):
        blob = bytearray(path.read_bytes())
        blob[len(blob) // 2] ^= 0xFF
        path.write_bytes(bytes(blob))
    (run / "checkpoints" / ".ckpt-000099.cosil.x.tmp").write_bytes(b"half")  # a torn write
    before = snapshot(run)
    assert cli_main(["resume", str(run)]) == 2
    err = capsys.readouterr().err
    assert "no usable checkpoint" in err and "--restart" in err
    assert err.count("Nothing was changed") == 1  # said once, and true:
    assert snapshot(run) == before  # status, log.txt, the lock file included
    assert all(p.name in err for p in checkpoints(run))  # each one named, with why
    assert cli_main(["resume", str(run), "--restart"]) == 0  # asked for: starts over
    assert RunDir(run).status == "completed"


@pytest.mark.parametrize("with_lock", [True, False], ids=["cp-r", "without-lock"])
def test_a_copy_without_checkpoints_is_refused_changing_nothing(
    finished, tmp_path, monkeypatch, capsys, with_lock
) -> None:
    """A colleague's run copied without its checkpoints: resume refuses and the copy (status,
    files, folders, even the lock file) stays byte for byte as it was, and no cache appears."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    run = tmp_path / "run"
    shutil.copytree(finished, run, ignore=shutil.ignore_patterns(*([] if with_lock else [".lock"])))
    for sub in ("checkpoints", "buffers", "tb"):
        shutil.rmtree(run / sub)
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**config, "cache_dir": str(tmp_path / "c")}))
    RunDir(run).set_status("running")
    before = snapshot(run)
    assert cli_main(["resume", str(run)]) == 2
    err = capsys.readouterr().err
    assert err.count("were the checkpoints deleted?") == 1  # once: no ERROR log line too
    assert "Nothing was changed" in err and f"cosil resume {run} --restart" in err
    assert snapshot(run) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no cache, default or own


def snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every entry under ``folder`` (hidden ones too): a file's bytes, None for a folder."""
    return {
        str(p.relative_to(folder)): None if p.is_dir() else p.read_bytes()
        for p in sorted(folder.rglob("*"))
    }


def test_a_missing_chunk_falls_back_to_the_older_checkpoint(run, finished) -> None:
    newest = read_meta(checkpoints(run)[-1])
    last_chunk = newest["p_manifest"]["chunks"][-1]["file"]
    (run / "buffers" / "P" / last_chunk).unlink()  # only the newest checkpoint needs it
    assert cli_main(["resume", str(run)]) == 0
    log = (run / "log.txt").read_text()
    assert f"skipping checkpoint {checkpoints(run)[-1].name}" in log and last_chunk in log
    assert "resumed from the checkpoint at episode 6" in log
    assert RunDir(run).status == "completed"
    assert metrics(run) == metrics(finished)  # the last design retrained, identically


def test_resume_without_the_buffers_refuses_and_makes_no_folder(run, capsys) -> None:
    """Checking the checkpoints reads P's chunks; it never makes the folder they were in."""
    shutil.rmtree(run / "buffers")
    before = snapshot(run)
    assert cli_main(["resume", str(run)]) == 2
    err = capsys.readouterr().err
    assert "no usable checkpoint" in err and "buffers/P is missing" in err
    assert snapshot(run) == before and not (run / "buffers").exists()


def test_an_edited_config_is_refused_with_a_field_by_field_diff(run, capsys) -> None:
    config = json.loads((run / "config.json").read_text())
    config["alpha"], config["designs"] = 0.5, config["designs"] + 3
    (run / "config.json").write_text(json.dumps(config))
    assert cli_main(["resume", str(run)]) == 2
    err = capsys.readouterr().err
    assert "alpha: checkpoint 0.2, config.json 0.5" in err and "designs: checkpoint" in err
    assert RunDir(run).status == "running"  # refused, not failed: restoring config.json fixes it


def test_designs_extends_a_finished_run_on_purpose(finished, tmp_path, capsys) -> None:
    run = tmp_path / "run"
    shutil.copytree(finished, run, ignore=shutil.ignore_patterns(".lock"))
    designs = json.loads((run / "config.json").read_text())["designs"]
    assert cli_main(["resume", str(run), "--designs", str(designs - 1)]) == 2
    assert "only extends" in capsys.readouterr().err
    assert cli_main(["resume", str(run), "--designs", str(designs + 1)]) == 0
    rows = (run / "designs.jsonl").read_text().splitlines()
    assert len(rows) == len((finished / "designs.jsonl").read_text().splitlines()) + 1
    assert json.loads((run / "config.json").read_text())["designs"] == designs + 1
    assert RunDir(run).meta["extensions"][-1] == {"designs": designs + 1, "from": designs}
    assert cli_main(["resume", str(run)]) == 0  # complete, and config.json now agrees


def test_a_bootstrap_of_another_seed_under_this_key_is_refused_and_rebuilt(tmp_path) -> None:
    seed0, seed3 = smoke(tmp_path / "c", seed=0), smoke(tmp_path / "c", seed=3)
    own = prepare_bootstrap(seed0)[0]
    planted = bootstrap_dir(seed3)
    shutil.copytree(own, planted, ignore=shutil.ignore_patterns(".lock"))
    with pytest.warns(RuntimeWarning, match="does not match its key"):
        path, checkpoint = prepare_bootstrap(seed3)
    assert path == planted and RunDir(path).config["seed"] == 3
    assert list(planted.parent.glob(f"{planted.name}.bad-*"))  # kept aside, not deleted
    design = lambda p: json.loads((p / "designs.jsonl").read_text().splitlines()[0])["design"]  # noqa: E731
    assert design(path) != design(own)


def test_a_bootstrap_with_corrupt_checkpoints_is_rebuilt(tmp_path) -> None:
    config = smoke(tmp_path / "c")
    path = prepare_bootstrap(config)[0]
    for ckpt in checkpoints(path):
        ckpt.write_bytes(ckpt.read_bytes()[:100])
    with pytest.warns(RuntimeWarning, match="not usable"):
        again, checkpoint = prepare_bootstrap(config)
    assert again == path and checkpoint.step > 0


def test_a_truncated_expert_is_reported_set_aside_and_rebuilt(tmp_path) -> None:
    config = make_config("halfcheetah", "cosil", "smoke", cache_dir=str(tmp_path / "c"))
    config = config.replace(bootstrap_designs=0)
    prepare_shared(config, log=lambda _m: None)
    path = expert_cache_path(config)
    good = np.load(path)["returns"].copy()
    path.write_bytes(path.read_bytes()[:200])
    with pytest.warns(RuntimeWarning, match="unreadable"):
        prepare_shared(config, log=lambda _m: None)
    np.testing.assert_array_equal(np.load(path)["returns"], good)  # rebuilt identically
    assert list(path.parent.glob(f"{path.name}.bad-*"))


def test_a_bootstrap_larger_than_the_buffer_is_adopted(tmp_path) -> None:
    """The bootstrap wrote more rows than P holds: the run takes over its chunk files (byte
    for byte) and its P store goes on from all of the bootstrap's rows."""
    config = smoke(tmp_path / "c", bootstrap_designs=3, episodes_per_design=1, buffer_capacity=50)
    train(config, tmp_path / "run", interactive=False)
    assert RunDir(tmp_path / "run").status == "completed"
    rows = (tmp_path / "run" / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 + config.schedule.designs
    shared, checkpoint = prepare_bootstrap(config)  # the cached one, not trained again
    theirs = checkpoint.meta["p_manifest"]
    assert theirs["n_rows"] > 50  # more than P holds: the case under test
    for chunk in theirs["chunks"]:
        copied = tmp_path / "run" / "buffers" / "P" / chunk["file"]
        assert copied.read_bytes() == (shared / "buffers" / "P" / chunk["file"]).read_bytes()
    ours = read_meta(checkpoints(tmp_path / "run")[-1])["p_manifest"]
    assert ours["chunks"][: len(theirs["chunks"])] == theirs["chunks"]
    lengths = [int(r["episode_length"]) for r in csv.DictReader(rows)][3:]  # this run's own
    assert ours["n_rows"] == theirs["n_rows"] + sum(lengths)


def test_restart_with_designs_records_the_extension(finished, tmp_path) -> None:
    run = tmp_path / "run"
    shutil.copytree(finished, run, ignore=shutil.ignore_patterns(".lock"))
    designs = json.loads((run / "config.json").read_text())["designs"]
    assert cli_main(["resume", str(run), "--restart", "--designs", str(designs - 1)]) == 2
    assert cli_main(["resume", str(run), "--restart", "--designs", str(designs + 1)]) == 0
    assert json.loads((run / "config.json").read_text())["designs"] == designs + 1
    assert cli_main(["resume", str(run)]) == 0  # config.json and checkpoints agree


def test_a_link_planted_in_a_shared_bootstrap_is_not_copied(tmp_path) -> None:
    config = smoke(tmp_path / "c")
    path = prepare_bootstrap(config)[0]
    secret = tmp_path / "secret"
    secret.write_text("private key")
    policy = sorted((path / "policies").glob("design-*.cosil"))[0]
    policy.unlink()
    policy.symlink_to(secret)
    # The damaged entry is set aside, named, and rebuilt; nothing is read through the link.
    with pytest.warns(RuntimeWarning, match=f"{re.escape(str(policy))} is a symbolic link"):
        train(config, tmp_path / "run", interactive=False)
    copied = tmp_path / "run" / "policies" / policy.name
    assert copied.is_file() and not copied.is_symlink()
    assert b"private key" not in copied.read_bytes()
    assert RunDir(tmp_path / "run").status == "completed"
    assert list(path.parent.glob(f"{path.name}.bad-*"))  # kept for a look, never adopted


def colleagues_cache(run: Path, cache: str) -> None:
    """Make ``run`` a colleague's: its config.json names a cache on their machine."""
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**config, "cache_dir": cache}, indent=2))


def test_a_colleagues_cache_dir_is_neither_created_nor_needed_from_a_checkpoint(
    run, tmp_path, finished
) -> None:
    theirs = tmp_path / "root" / "studies" / "walker" / "cache"
    colleagues_cache(run, str(theirs))
    assert resume(run, interactive=False) is not None  # continued from its checkpoint
    assert RunDir(run).status == "completed" and metrics(run) == metrics(finished)
    assert not (tmp_path / "root").exists()


def test_a_colleagues_cache_dir_is_named_and_cache_dir_overrides_it(
    run, tmp_path, finished, capsys
) -> None:
    theirs = tmp_path / "root" / "studies" / "walker" / "cache"
    colleagues_cache(run, str(theirs))
    before = snapshot(run)
    # Starting over needs the shared bootstrap, so the cache: refused, naming file and field.
    assert cli_main(["resume", str(run), "--restart"]) == 2
    err = capsys.readouterr().err
    assert (
        f"{run / 'config.json'}: cache_dir = '{theirs}' does not exist on this machine; "
        "pass --cache-dir DIR"
    ) in err
    assert snapshot(run) == before and not (tmp_path / "root").exists()
    mine = tmp_path / "mine" / "cache"  # from this command line: made with its parents
    assert resume(run, interactive=False, restart=True, cache_dir=mine) is not None
    assert metrics(run) == metrics(finished)  # another cache, the same results
    assert any((mine / "bootstrap").iterdir()) and not (tmp_path / "root").exists()
    assert json.loads((run / "config.json").read_text())["cache_dir"] == str(theirs)
    assert RunDir(run).meta["resumes"][-1]["cache_dir"] == str(mine)
    # Its checkpoints now record the other cache: a later resume is not refused for that.
    RunDir(run).set_status("running")
    assert resume(run, interactive=False) is not None
    assert RunDir(run).status == "completed"


def test_a_relative_cache_dir_is_recorded_absolute(tmp_path, monkeypatch) -> None:
    """So a resume started from another folder finds the same cache."""
    import cosil.runs.lifecycle as lifecycle

    class Stop(Exception):
        pass

    def stop(config):  # the run is created and its config recorded; no training
        raise Stop

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(lifecycle, "prepare_bootstrap", stop)
    with pytest.raises(Stop):
        train(smoke(Path("my-cache")), tmp_path / "run", interactive=False)
    recorded = json.loads((tmp_path / "run" / "config.json").read_text())["cache_dir"]
    assert recorded == str(tmp_path / "my-cache") and (tmp_path / "my-cache").is_dir()


def test_a_cache_dir_flag_that_cannot_be_made_is_refused_changing_nothing(run, tmp_path) -> None:
    (tmp_path / "file").write_text("x")
    before = snapshot(run)
    with pytest.raises(ValueError, match="--cache-dir .*file/cache is not allowed: a parent"):
        resume(run, interactive=False, cache_dir=tmp_path / "file" / "cache")
    assert snapshot(run) == before


def test_restart_of_a_completed_run_says_it_does_not_redo_it(finished, tmp_path, capsys) -> None:
    copy = tmp_path / "done"
    shutil.copytree(finished, copy, ignore=shutil.ignore_patterns(".lock"))
    assert cli_main(["resume", str(copy), "--restart"]) == 0
    out = capsys.readouterr().out
    assert "already complete (--restart does not redo a completed run" in out
