"""Probes of a copied run's checkpoints and tables: rows no checkpoint covers, hostile
checkpoints with valid digests, a garbage row in the middle of metrics.csv. Each is a refusal
naming the file (or a fallback to the older intact checkpoint), never a silent restart and never
a traceback.

One finished smoke run (Co-Adaptation: no expert, so it is quick) is shared; each test damages
a copy of it."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from test_probe_readers import error_of

from cosil.coadapt.presets import make_config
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
    assert "--restart" in err
    assert (run / "metrics.csv").read_bytes() == before


def test_a_garbage_row_in_the_middle_of_metrics_is_refused_naming_its_line(run, capsys) -> None:
    lines = (run / "metrics.csv").read_text().splitlines(keepends=True)
    lines.insert(4, "garbage,row\n")
    (run / "metrics.csv").write_text("".join(lines))
    before = (run / "metrics.csv").read_bytes()
    err = error_of(capsys, ["resume", str(run)])
    assert "metrics.csv line 5 is not an episode row" in err
    assert (run / "metrics.csv").read_bytes() == before
