"""Bad input gets a clear error (field or path, value, what is allowed) before any work or
directory is created; valid input that looks odd (a design on its bound) is accepted."""

from __future__ import annotations

import json
import os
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
        (["render", "walker", "--out", "{tmp}/file/a.png"], "file is not a directory"),
        (["report", "{tmp}", "--out", "{tmp}/file"], "is not a directory"),
        (["sweep", "--robots", "walker", "--methods", "cosil", "--out", ""], "--out '' is empty"),
        (["sweep", "--robots", "walker", "--methods", "cosil", "--out", "{tmp}/run"], "is a cosil"),
    ],
)
def test_output_paths_and_sizes_are_checked_first(tmp_path, capsys, argv, expected) -> None:
    (tmp_path / "file").write_text("x")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.json").write_text("{}")  # a run directory, not a sweep's
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    try:
        code = cli_main(argv)
    except SystemExit as exc:  # argparse's own usage error
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and expected in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "run"]  # nothing written
    assert os.listdir(tmp_path / "run") == ["config.json"]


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


def test_train_and_resume_never_send_the_user_to_each_other(tmp_path, capsys) -> None:
    foreign = tmp_path / "notarun"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("x")
    err = error_of(capsys, ["resume", str(foreign)])
    assert "holds no config.json" in err and "empty or new directory" in err
    assert "cosil resume" not in err and "start a new run there" not in err
    err = error_of(capsys, [*TRAIN, "--out", str(foreign), "--cache-dir", str(tmp_path / "c")])
    assert "holds no cosil run" in err and "choose an empty or new --out" in err
    assert "cosil resume" not in err
    missing = tmp_path / "missing"
    err = error_of(capsys, ["resume", str(missing)])
    assert f"run directory {missing} does not exist" in err and "instead" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notarun"]  # nothing created
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("own_cache", [True, False], ids=["--cache-dir", "default"])
def test_a_refused_out_creates_no_cache(tmp_path, capsys, monkeypatch, own_cache) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    (tmp_path / "notarun").mkdir()
    (tmp_path / "notarun" / "x").write_text("x")
    (tmp_path / "file").write_text("x")
    cache = ["--cache-dir", str(tmp_path / "newcache" / "deep")] if own_cache else []
    for out in (tmp_path / "notarun", tmp_path / "file" / "run"):
        error_of(capsys, [*TRAIN, "--out", str(out), *cache])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "notarun"]


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc")
def test_a_place_that_refuses_new_directories_is_refused_first(tmp_path, capsys, monkeypatch):
    """/proc takes no new directory, even from root (for whom ``os.access`` says yes)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    err = error_of(capsys, [*TRAIN, "--out", "/proc/cosil-test/run"])
    assert "--out /proc/cosil-test/run cannot be created: /proc cannot hold" in err
    assert cli_main(["demo", "walker", "--out", "/proc/cosil-test"]) == 2
    out, err = capsys.readouterr()
    assert "--out /proc/cosil-test: /proc is not a writable directory" in err
    assert "design 0" not in out  # refused before any episode
    assert list(tmp_path.iterdir()) == []  # no cache made for the refused run


def test_a_cache_dir_from_a_runs_config_is_never_made_with_parents(tmp_path) -> None:
    from cosil.coadapt.presets import make_config
    from cosil.runs.preflight import ensure_cache

    origin = tmp_path / "run" / "config.json"

    def config(cache: Path):
        return make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(cache))

    for theirs in (tmp_path / "root" / "studies" / "cache", Path("/proc/colleague/cache")):
        with pytest.raises(ValueError) as info:
            ensure_cache(config(theirs), origin)
        assert str(info.value) == (
            f"{origin}: cache_dir = '{theirs}' does not exist on this machine; pass --cache-dir DIR"
        )
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match=f"{re.escape(str(origin))}: .*not a directory.*--cache"):
        ensure_cache(config(tmp_path / "file"), origin)
    assert not (tmp_path / "root").exists()
    assert ensure_cache(config(tmp_path / "cache"), origin).is_dir()  # its parent is here
    deep = tmp_path / "new" / "deep" / "cache"
    assert ensure_cache(config(deep), None).is_dir()  # from the command line: with parents


def test_a_cache_dir_from_a_runs_config_must_be_a_cosil_cache_of_yours(tmp_path) -> None:
    # A colleague's config.json chooses where resume writes experts and bootstrap runs.
    from cosil.coadapt.presets import make_config
    from cosil.runs.preflight import ensure_cache

    origin = tmp_path / "run" / "config.json"
    home = tmp_path / "home"
    (home / "thesis").mkdir(parents=True)
    (home / "notes.txt").write_text("x")
    config = make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(home))
    with pytest.raises(ValueError) as info:
        ensure_cache(config, origin)
    assert str(info.value) == (
        f"{origin}: cache_dir = '{home}' is not allowed: it holds notes.txt, thesis; allowed: "
        "a cosil cache (experts/, bootstrap/) or a new folder; pass --cache-dir DIR"
    )
    assert sorted(p.name for p in home.iterdir()) == ["notes.txt", "thesis"]
    root = make_config("halfcheetah", "coadapt", "smoke", cache_dir="/")
    with pytest.raises(ValueError, match=r"it holds \S+.*allowed: a cosil cache"):
        ensure_cache(root, origin)
    cache = tmp_path / "cache"
    (cache / "experts").mkdir(parents=True)
    mine = make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(cache))
    assert ensure_cache(mine, origin) == cache  # a cache of yours is used
    assert ensure_cache(config, None) == home  # named on the command line: your choice


def test_a_cache_dir_flag_that_is_a_file_is_refused_first(tmp_path) -> None:
    from cosil.runs.lifecycle import resume

    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match=f"--cache-dir {tmp_path / 'file'} is not allowed"):
        resume(tmp_path / "missing", cache_dir=tmp_path / "file")  # before the run is looked at


def test_resume_takes_cache_dir_and_says_it_changes_no_result(monkeypatch, capsys) -> None:
    import argparse

    from cosil.cli import resume as resume_cli
    from cosil.runs import lifecycle

    parser = argparse.ArgumentParser(prog="cosil")
    resume_cli.add_parser(parser.add_subparsers())
    got = {}
    monkeypatch.setattr(lifecycle, "resume", lambda out, **kw: got.update(out=out, **kw))
    args = parser.parse_args(["resume", "RUN", "--cache-dir", "/here/cache"])
    assert args.run(args) == 0
    assert got == {"out": "RUN", "restart": False, "designs": None, "cache_dir": "/here/cache"}
    with pytest.raises(SystemExit):
        parser.parse_args(["resume", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "only holds the shared expert demonstrations and bootstrap runs" in text
    assert "no result changes" in text


def test_a_run_of_more_episodes_than_memory_and_tables_hold_is_refused_before_its_folder(
    tmp_path, capsys
) -> None:
    out = tmp_path / "run"
    argv = [*TRAIN, "--designs", "99999999999999", "--out", str(out)]
    err = error_of(capsys, [*argv, "--cache-dir", str(tmp_path / "c")])
    assert "designs = 99999999999999 is not allowed here" in err
    assert not out.exists() and not (tmp_path / "c").exists()


def test_resume_refuses_extending_a_run_beyond_memory_changing_nothing(run, capsys) -> None:
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    err = error_of(capsys, ["resume", str(run), "--designs", "99999999999999"])
    assert "designs = 99999999999999 is not allowed here" in err
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before


def test_networks_larger_than_memory_are_refused_before_any_folder(tmp_path, capsys) -> None:
    config = tmp_path / "big.json"
    config.write_text(json.dumps({"preset": "smoke", "hidden_sizes": [100000000, 100000000]}))
    out, cache = tmp_path / "run", tmp_path / "c"
    argv = [*TRAIN, "--config", str(config), "--out", str(out), "--cache-dir", str(cache)]
    err = error_of(capsys, argv)
    assert "hidden_sizes = [100000000, 100000000] is not allowed here" in err
    assert not out.exists() and not cache.exists()


def test_a_design_sequence_whose_config_the_run_could_not_read_back_is_refused(
    tmp_path, capsys, monkeypatch
) -> None:
    # With cosil's limit lowered to 1 MiB: 16 MiB takes 130,000 designs, and checking each
    # costs the suite 20 s.
    monkeypatch.setattr("cosil.runs.preflight.JSON_LIMIT", 1 << 20)
    line = json.dumps({"design_id": 1, "design": [0.123456789012345] * 6, "phase": "x"})
    (tmp_path / "designs.jsonl").write_text((line + "\n") * 9_000)
    out = tmp_path / "run"
    argv = [*TRAIN, "--design-sequence", str(tmp_path / "designs.jsonl"), "--out", str(out)]
    err = error_of(capsys, [*argv, "--cache-dir", str(tmp_path / "c")])
    assert "config.json of 1.4 MiB, more than the 1 MiB cosil reads back" in err
    assert not out.exists()


def test_the_closing_hint_of_a_run_of_ones_own_robot_names_its_module(monkeypatch) -> None:
    from cosil.cli.sizes import report_hint
    from cosil.envs import ROBOT_MODULES_ENV, ROBOTS, RobotEntry

    monkeypatch.setitem(ROBOTS, "hopper", RobotEntry("hopper", "h-v0", "cosil_robot_h:H", 10))
    monkeypatch.setenv(ROBOT_MODULES_ENV, "/somewhere/hopper robot.py")
    hint = report_hint(Path("runs/h"), "hopper")
    assert "cosil --robot-module '/somewhere/hopper robot.py' report runs/h" in hint
    assert "cosil report runs/h writes h-report/ here" in report_hint(Path("runs/h"), "halfcheetah")
