"""Probes of a finished smoke run's copy: checkpoints whose digests verify but whose trees are
wrong in one field each, rows no checkpoint covers (as the sweep resumes them too), a NaN or
non-UTF-8 episode table, a sweep job meeting what the command line refuses. Each is a refusal
naming the path (or a fallback to the intact checkpoint), never a silent restart or a traceback.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_probe_readers import error_of, no_hang

from cosil.cli import main as cli_main
from cosil.coadapt.presets import make_config
from cosil.runs.checkpoint import load_tree, save_tree
from cosil.runs.lifecycle import train
from cosil.runs.rundir import RunDir
from cosil.sweep.jobs import REFUSED, Job
from cosil.sweep.worker import worker_main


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


def newest(run: Path) -> Path:
    return sorted((run / "checkpoints").glob("ckpt-*.cosil"))[-1]


def wrong_trees(state: dict, meta: dict) -> dict[str, tuple[dict, dict]]:
    """One field wrong each (the probe's cases), the rest as the intact checkpoint holds it."""
    progress, designs = state["progress"], state["designs"]
    width = state["design"].shape[0]
    features = np.zeros((4, 3))
    return {
        "demos a string": ({**state, "demos": "garbage"}, meta),
        "design_diagnostics a number": ({**state, "design_diagnostics": 7}, meta),
        "a float32 key": ({**state, "key": state["key"].astype(np.float32)}, meta),
        "a design score 'high'": (
            {**state, "designs": [designs[0], {**designs[1], "score": "high"}, *designs[2:]]},
            meta,
        ),
        "recent a pair of number and string": ({**state, "recent": [[1, "a"]]}, meta),
        "design_returns of strings": (
            {**state, "progress": {**progress, "design_returns": ["x"]}},
            meta,
        ),
        "p_rows 1e9": ({**state, "p_rows": 10**9}, meta),
        "progress.episode 1e6": ({**state, "progress": {**progress, "episode": 10**6}}, meta),
        "three demonstrations": (
            {**state, "demos": {"episodes": [features] * 3, "returns": [1.0] * 3}},
            meta,
        ),
        "a design of the wrong width": (
            {**state, "designs": [{**designs[0], "design": [0.1] * (width + 1)}, *designs[1:]]},
            meta,
        ),
    }


def test_wrong_trees_with_valid_digests_fall_back_to_the_intact_checkpoint(
    run, capsys, hostile_writer
) -> None:
    state, meta = load_tree(newest(run), with_meta=True)
    cases = wrong_trees(state, meta)
    for step, (tree, record) in enumerate(cases.values(), 100):
        save_tree(run / "checkpoints" / f"ckpt-{step:06d}.cosil", tree, meta=record)
    before = (run / "metrics.csv").read_bytes()
    code = cli_main(["resume", str(run)])
    err = capsys.readouterr().err
    assert code == 0 and "Traceback" not in err, err
    log = (run / "log.txt").read_text()
    for step, why in enumerate(cases, 100):
        assert f"skipping checkpoint ckpt-{step:06d}.cosil" in log, why
    assert RunDir(run).status == "completed"
    assert (run / "metrics.csv").read_bytes() == before


def lose_checkpoints(run: Path, *, empty_designs: bool = False) -> None:
    shutil.rmtree(run / "checkpoints")
    (run / "checkpoints").mkdir()
    if empty_designs:
        (run / "designs.jsonl").write_text("")


def test_resume_refuses_rows_whose_checkpoints_were_deleted_and_designs_emptied(
    run, capsys
) -> None:
    lose_checkpoints(run, empty_designs=True)
    before = (run / "metrics.csv").read_bytes()
    err = error_of(capsys, ["resume", str(run)])
    assert "no checkpoint covers them" in err and "--restart" in err
    assert (run / "metrics.csv").read_bytes() == before


def job_of(run: Path, tmp_path: Path) -> Job:
    payload = {"run_dir": str(run), "config": json.loads((run / "config.json").read_text())}
    return Job("run", "r", 1, payload, str(tmp_path / "job.log"), str(tmp_path / "res.json"))


def sweep_job(capsys, run: Path, tmp_path: Path) -> str:
    with no_hang():
        code = worker_main([json.dumps(job_of(run, tmp_path).to_dict())])
    out = capsys.readouterr()
    assert code == REFUSED, out  # refused once: the scheduler does not retry it
    assert "Traceback" not in out.err
    return out.out


def test_a_sweep_job_refuses_rows_whose_checkpoints_were_deleted(run, tmp_path, capsys) -> None:
    lose_checkpoints(run, empty_designs=True)
    before = (run / "metrics.csv").read_bytes()
    assert "no checkpoint covers them" in sweep_job(capsys, run, tmp_path)
    assert (run / "metrics.csv").read_bytes() == before


def test_a_sweep_job_refuses_once_what_resume_refuses(run, tmp_path, capsys) -> None:
    (run / "metrics.csv").unlink()
    os.mkfifo(run / "metrics.csv")
    out = sweep_job(capsys, run, tmp_path)
    assert "metrics.csv" in out and "not a regular file" in out


def test_a_nan_episode_row_a_checkpoint_counts_is_refused(run, capsys) -> None:
    lines = (run / "metrics.csv").read_text().splitlines(keepends=True)
    cells = lines[3].split(",")
    cells[2] = "nan"
    lines[3] = ",".join(cells)
    (run / "metrics.csv").write_text("".join(lines))
    err = error_of(capsys, ["resume", str(run)])
    assert "metrics.csv line 4 is not an episode row" in err


def test_a_non_utf8_metrics_table_is_refused_naming_it(run, capsys) -> None:
    with open(run / "metrics.csv", "ab") as f:
        f.write(b"\xff\xfe,1\n")
    err = error_of(capsys, ["resume", str(run)])
    assert "metrics.csv is not UTF-8 text" in err


def test_a_sweep_never_writes_through_a_planted_cache_link(tmp_path, capsys) -> None:
    sweep, victim = tmp_path / "S", tmp_path / "T"
    sweep.mkdir()
    victim.mkdir()
    (sweep / ".cache").symlink_to(victim)
    argv = ["sweep", "--robots", "halfcheetah", "--methods", "coadapt", "--seeds", "1"]
    err = error_of(capsys, [*argv, "--preset", "smoke", "--out", str(sweep)])
    assert ".cache" in err and "symbolic link" in err
    assert list(victim.iterdir()) == []


def test_a_copied_sweep_resumes_its_runs_with_its_own_cache(run, tmp_path, capsys) -> None:
    config = json.loads((run / "config.json").read_text())
    original = tmp_path / "original" / ".cache"
    (run / "config.json").write_text(json.dumps({**config, "cache_dir": str(original)}))
    job = job_of(run, tmp_path)
    own = tmp_path / "copy" / ".cache"
    job.payload["config"]["cache_dir"] = str(own)
    assert worker_main([json.dumps(job.to_dict())]) == 0, capsys.readouterr()
    resumed = json.loads((run / "meta.json").read_text())["resumes"][-1]
    assert resumed["cache_dir"] == str(own)
    assert not original.exists()


def test_a_fifo_log_is_named_not_a_regular_file_and_the_lock_keeps_its_writer(run, capsys) -> None:
    (run / "log.txt").unlink()
    os.mkfifo(run / "log.txt")
    (run / ".lock").write_text("4242\n")  # the last writer's PID
    err = error_of(capsys, ["resume", str(run)])
    assert "log.txt is not a regular file (a FIFO)" in err
    assert "No such device" not in err
    assert (run / ".lock").read_text() == "4242\n"


def test_a_fifo_config_is_named_not_a_regular_file(run, capsys) -> None:
    (run / "config.json").unlink()
    os.mkfifo(run / "config.json")
    err = error_of(capsys, ["resume", str(run)])
    assert "config.json is not a regular file" in err and "holds no config.json" not in err


def test_a_report_of_a_run_with_an_empty_design_table_is_no_traceback(run, tmp_path, capsys):
    (run / "designs.jsonl").write_text("")
    RunDir(run).set_status("completed")
    code = cli_main(["report", str(run), "--out", str(tmp_path / "report"), "--no-render"])
    out = capsys.readouterr()
    assert "Traceback" not in out.err + out.out
    if code == 0:  # reported: the exploration section says why it is empty
        page = (tmp_path / "report" / "index.html").read_text()
        assert "no finished designs yet: exploration not computed" in page
    else:
        assert code == 2 and str(run) in out.err


def test_a_run_from_before_the_start_state_rules_goes_on_with_the_rule_it_ran(run):
    from cosil.runs.lifecycle import _config_of

    assert _config_of(RunDir(run), None).design.surrogate_states == "candidate"
    path = run / "config.json"
    values = json.loads(path.read_text())
    del values["surrogate_states"]  # as cosil 0.5 wrote it
    path.write_text(json.dumps(values))
    assert _config_of(RunDir(run), None).design.surrogate_states == "swapped"
