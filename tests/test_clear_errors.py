"""Bad input gets a clear error (field or path, value, what is allowed) before any work or
directory is created; valid input that looks odd (a design on its bound) is accepted."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

import cosil
from cosil.cli import main as cli_main

TRAIN = ["train", "halfcheetah", "--preset", "smoke"]


def error_of(capsys, argv: list[str], code: int = 2) -> str:
    assert cli_main(argv) == code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        (["--buffer-capacity", str(10**12)], r"buffer_capacity = 1000000000000 .* GiB"),
        (["--seed", str(2**70)], r"seed = 1180591620717411303424 is not allowed"),
        (
            ["--seed", str(2**40)],
            r"seed = 1099511627776 is not allowed; it must be in \[0, 2\*\*32\)",
        ),
        (["--tau", "5"], r"tau = 5.0 is not allowed; it must be in \(0, 1\]"),
        (["--lr", "inf"], r"lr = inf is not allowed; it must be a finite number"),
        (["--omega", "nan"], r"omega = nan is not allowed"),
    ],
)
def test_bad_config_values_fail_before_the_run_directory(tmp_path, capsys, flags, expected):
    out = tmp_path / "run"
    err = error_of(capsys, [*TRAIN, *flags, "--out", str(out), "--cache-dir", str(tmp_path)])
    assert re.search(expected, err), err
    assert not out.exists()


def test_a_cache_dir_that_is_a_file_or_cannot_be_created_is_named(tmp_path, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for cache in (blocker, blocker / "sub"):
        out = tmp_path / "run"
        err = error_of(capsys, [*TRAIN, "--out", str(out), "--cache-dir", str(cache)])
        assert f"cache_dir = '{cache}' is not allowed" in err
        assert not out.exists()


def test_out_that_is_a_file_is_not_told_to_resume(tmp_path, capsys) -> None:
    out = tmp_path / "file"
    out.write_text("x")
    err = error_of(capsys, [*TRAIN, "--out", str(out), "--cache-dir", str(tmp_path)])
    assert "is not a directory" in err and "resume" not in err


def test_a_config_json_with_a_wrong_type_is_named_on_resume(tmp_path, capsys) -> None:
    from cosil.coadapt.presets import make_config
    from cosil.runs.rundir import RunDir

    run = RunDir.create(tmp_path / "run", make_config("halfcheetah", "coadapt", "smoke").to_dict())
    run.release()
    config = json.loads(run.config_path.read_text())
    config["seed"] = "abc"
    run.config_path.write_text(json.dumps(config))
    err = error_of(capsys, ["resume", str(run.path)])
    assert "config.json: seed = 'abc' is not allowed" in err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["render", "walker", "--width", "0", "--out", "{tmp}/a.png"], "argument --width: '0'"),
        (["render", "walker", "--out", "{tmp}/missing/a.png"], "does not exist"),
        (["render", "walker", "--out", "{tmp}/a.txt"], "allowed file types"),
        (["video", "{tmp}", "--out", "{tmp}/missing/a.mp4"], "does not exist"),
        (["report", "{tmp}", "--out", "{tmp}/file"], "is not a directory"),
    ],
)
def test_output_paths_and_sizes_are_checked_first(tmp_path, capsys, argv, expected) -> None:
    (tmp_path / "file").write_text("x")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    try:
        code = cli_main(argv)
    except SystemExit as exc:  # argparse's own usage error
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and expected in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # nothing written


@pytest.mark.parametrize("robot", sorted(cosil.envs.ROBOTS))
def test_every_design_on_its_printed_bounds_is_accepted(robot, tmp_path) -> None:
    """A design typed from what a run or report prints (bounds to 6 digits) is accepted."""
    env = cosil.envs.make(robot).unwrapped
    for bound in (env.design_space.low, env.design_space.high):
        typed = [float(f"{v:.6g}") for v in bound]
        env.reset(seed=0, options={"design": typed})
        assert (env.design >= env.design_space.low).all()
        assert (env.design <= env.design_space.high).all()
    with pytest.raises(ValueError, match=r"design\[0\].*outside its bounds"):
        env.set_design(env.design_space.low * 0.9)


def test_a_malformed_designs_row_is_named_with_its_line(tmp_path, capsys) -> None:
    from cosil.runs.metrics import DesignLog, EpisodeLog
    from cosil.runs.rundir import RunDir

    run = RunDir.create(tmp_path / "run", {"robot": "walker", "method": "cosil", "seed": 0})
    run.release()
    EpisodeLog(run.metrics_path).close()
    DesignLog(run.designs_path).close()
    with open(run.designs_path, "a") as f:
        f.write('{"design": [0.1]}\n')
    err = error_of(capsys, ["report", str(run.path), "--out", str(tmp_path / "rep")])
    assert "designs.jsonl line 1: design_id = None" in err
    (run.designs_path).write_text("[1, 2]\n")
    err = error_of(capsys, ["report", str(run.path), "--out", str(tmp_path / "rep")])
    assert "line 1: a list; allowed: a JSON object" in err
    assert Path(tmp_path / "rep").exists() is False
