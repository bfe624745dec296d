"""Probes of a copied run's checkpoints and tables: rows no checkpoint covers, hostile
checkpoints with valid digests, a garbage row in the middle of metrics.csv. Each is a refusal
naming the file (or a fallback to the older intact checkpoint), never a silent restart and never
a traceback.

One finished smoke run (Co-Adaptation: no expert, so it is quick) is shared; each test damages
a copy of it."""

from __future__ import annotations

import os
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from test_probe_readers import error_of

from cosil.cli import main as cli_main
from cosil.coadapt.presets import make_config
from cosil.runs.checkpoint import CheckpointError, load_tree, save_tree
from cosil.runs.lifecycle import train
from cosil.runs.rundir import RunDir


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("finished")
    config = make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(tmp / "cache"))
    train(config, tmp / "run", interactive=False)
    return tmp / "run"


@pytest.fixture
def run(finished: Path, tmp_path: Path) -> Path:
    """A copy of the finished run, marked as interrupted so that resume has work to do."""
    copy = tmp_path / "run"
    shutil.copytree(finished, copy, ignore=shutil.ignore_patterns(".lock"))
    RunDir(copy).set_status("running")
    return copy


def checkpoints(run: Path) -> list[Path]:
    return sorted((run / "checkpoints").glob("ckpt-*.cosil"))


def test_rows_no_checkpoint_covers_are_a_refusal_not_a_silent_restart(run, capsys) -> None:
    for p in checkpoints(run):
        p.unlink()
    before = (run / "metrics.csv").read_bytes()
    err = error_of(capsys, ["resume", str(run)])
    assert "metrics.csv has 9 episode rows but no checkpoint covers them" in err
    assert "3 designs finished" in err
    assert "--restart" in err
    assert (run / "metrics.csv").read_bytes() == before


def _killed_in_its_first_checkpoint(run: Path) -> None:
    """As a run killed while writing its first checkpoint: design 0's row and episodes are
    written (the row comes before the checkpoint at the design's end), nothing else."""
    import json

    for p in checkpoints(run):
        p.unlink()
    first = json.loads((run / "designs.jsonl").read_text().splitlines()[0])
    (run / "designs.jsonl").write_text(json.dumps(first) + "\n")
    lines = (run / "metrics.csv").read_text().splitlines(keepends=True)
    (run / "metrics.csv").write_text("".join(lines[: 1 + first["episodes"]]))
    meta = json.loads((run / "meta.json").read_text())
    del meta["checkpointed"]
    (run / "meta.json").write_text(json.dumps(meta))


def test_a_run_killed_in_its_first_checkpoint_write_starts_over(run, finished, capsys) -> None:
    _killed_in_its_first_checkpoint(run)
    assert cli_main(["resume", str(run)]) == 0
    assert "no checkpoint was written yet" in (run / "log.txt").read_text()
    assert RunDir(run).status == "completed"
    for name in ("metrics.csv", "designs.jsonl"):  # the run it would have been, wall times apart
        got, want = ((d / name).read_text() for d in (run, finished))
        strip = re.compile(r'"?wall_time"?: ?[0-9.e+]+|,[0-9.]+$|"seconds": [0-9.e+-]+', re.M)
        assert strip.sub("", got) == strip.sub("", want), name


def test_episodes_past_the_first_design_without_a_checkpoint_are_a_refusal(run, capsys) -> None:
    """An older cosil kept no record of its checkpoints: a design under way after the first
    means a checkpoint was written and lost, not a kill inside the first one."""
    _killed_in_its_first_checkpoint(run)
    lines = (run / "metrics.csv").read_text().splitlines(keepends=True)
    (run / "metrics.csv").write_text("".join(lines) + lines[-1].replace("0,", "1,", 1))
    err = error_of(capsys, ["resume", str(run)])
    assert "episodes ran (a checkpoint follows each design)" in err and "--restart" in err


def test_one_design_row_with_a_checkpoint_on_record_is_still_a_refusal(run, capsys) -> None:
    _killed_in_its_first_checkpoint(run)
    RunDir(run).mark_checkpointed()  # then its checkpoints were deleted
    err = error_of(capsys, ["resume", str(run)])
    assert "records one was written" in err and "were the checkpoints deleted?" in err


def test_a_garbage_row_in_the_middle_of_metrics_is_refused_naming_its_line(run, capsys) -> None:
    lines = (run / "metrics.csv").read_text().splitlines(keepends=True)
    lines.insert(4, "garbage,row\n")
    (run / "metrics.csv").write_text("".join(lines))
    before = (run / "metrics.csv").read_bytes()
    err = error_of(capsys, ["resume", str(run)])
    assert "metrics.csv line 5 is not an episode row" in err
    assert (run / "metrics.csv").read_bytes() == before


def plant_hostile(run: Path) -> dict[int, str]:
    """Checkpoints newer than the run's last intact one, each with a valid digest but a tree or
    header the run cannot use; returns step -> what is wrong."""
    newest = checkpoints(run)[-1]
    state, meta = load_tree(newest, with_meta=True)
    hostile = {
        10: ({}, meta, "empty tree"),
        11: ({**state, "population": []}, meta, "no networks"),
        12: ({**state, "progress": "x"}, meta, "progress a string"),
        13: ({**state, "design": np.array(["ab"] * 6)}, meta, "a <U2 design"),
        14: ({k: v for k, v in state.items() if k != "current"}, meta, "no buffer"),
        15: (state, {**meta, "metrics_rows": "9"}, "a row count that is a string"),
        16: (state, {**meta, "episode": 10**5000}, "a 5000-digit integer"),
        17: ({**state, "design_rng": {**state["rng"], "state": {"state": -1, "inc": 1}}}, meta,
             "a design stream whose state overflows"),
        18: ({**state, "rng": np.random.MT19937(0).state}, meta, "an MT19937 learning stream"),
    }  # fmt: skip
    limit = sys.get_int_max_str_digits()
    sys.set_int_max_str_digits(0)  # only to write the 5000-digit header
    try:
        for step, (tree, record, _) in hostile.items():
            save_tree(run / "checkpoints" / f"ckpt-{step:06d}.cosil", tree, meta=record)
    finally:
        sys.set_int_max_str_digits(limit)
    return {step: why for step, (_, _, why) in hostile.items()}


def test_hostile_checkpoints_with_valid_digests_fall_back_to_the_intact_one(
    run, capsys, hostile_writer
) -> None:
    hostile = plant_hostile(run)
    before = (run / "metrics.csv").read_bytes()
    code = cli_main(["resume", str(run)])
    err = capsys.readouterr().err
    assert code == 0 and "Traceback" not in err, err
    skipped = (run / "log.txt").read_text()  # the run's log holds the warnings
    for step, why in hostile.items():
        assert f"ckpt-{step:06d}.cosil" in skipped, why
    assert RunDir(run).status == "completed"
    assert (run / "metrics.csv").read_bytes() == before


@pytest.mark.parametrize("dtype", ["<U2", "|V8", "<M8[s]"])
def test_arrays_that_are_not_numbers_are_refused_naming_the_file(
    tmp_path, dtype, hostile_writer
) -> None:
    path = tmp_path / "ckpt-000001.cosil"
    save_tree(path, {"x": np.zeros(3, dtype)})
    with pytest.raises(CheckpointError, match=r"ckpt-000001.cosil .*not allowed"):
        load_tree(path)


def test_resume_designs_with_a_linked_buffer_directory_writes_nothing_there(run, tmp_path, capsys):
    target = tmp_path / "elsewhere"
    (run / "buffers" / "P").rename(target)
    (run / "buffers" / "P").symlink_to(target)
    before = sorted(os.listdir(target))
    err = error_of(capsys, ["resume", str(run), "--designs", "5"])
    assert "buffers/P" in err and "symbolic link" in err
    assert sorted(os.listdir(target)) == before
