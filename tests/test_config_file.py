"""`cosil train --config FILE` and `--print-config`; `cosil --version`; `python -m cosil`."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

import cosil
from cosil.cli import main
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.presets import METHOD_PRESETS, ROBOT_PRESETS, SIZE_PRESETS, make_config
from cosil.runs.cache import bootstrap_dir, expert_cache_path
from cosil.sweep.plan import config_digest


def printed(capsys, *argv: str) -> dict:
    assert main(["train", *argv, "--print-config"]) == 0
    return json.loads(capsys.readouterr().out)


def write_json(path, values: dict) -> str:
    path.write_text(json.dumps(values, default=list), encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("robot", sorted(ROBOT_PRESETS))
def test_every_preset_config_json_round_trips_to_the_same_run(tmp_path, capsys, robot) -> None:
    for method in METHOD_PRESETS:
        for preset in SIZE_PRESETS:
            config = make_config(robot, method, preset, seed=3, reward_scale="authors")
            file = write_json(tmp_path / "config.json", config.to_dict())
            again = CoDesignConfig.from_dict(printed(capsys, "--config", file))
            assert again == config, (method, preset)
            assert again.to_dict() == config.to_dict()
            assert expert_cache_path(again) == expert_cache_path(config)
            assert bootstrap_dir(again) == bootstrap_dir(config)
            assert config_digest(again) == config_digest(config)


def test_printed_config_is_what_train_would_run(capsys) -> None:
    flags = ("walker", "--method", "coil", "--preset", "smoke", "--seed", "4", "--lr", "0.01")
    assert printed(capsys, *flags) == json.loads(
        json.dumps(make_config("walker", "coil", "smoke", 4, lr=0.01).to_dict())
    )


def test_flags_win_over_the_file_field_by_field(tmp_path, capsys) -> None:
    config = make_config("halfcheetah", "cosil", "smoke", seed=1)
    file = write_json(tmp_path / "c.json", config.to_dict())
    got = printed(capsys, "--config", file, "--lr", "0.002", "--seed", "5", "--pso-particles", "9")
    want = config.to_dict() | {"lr": 0.002, "seed": 5, "pso_particles": 9}
    assert got == json.loads(json.dumps(want))  # omega_opt, alpha and all else as in the file


def test_a_partial_file_takes_the_rest_from_its_presets(tmp_path, capsys) -> None:
    file = write_json(tmp_path / "c.json", {"robot": "walker", "preset": "quick", "omega": 0.3})
    want = make_config("walker", "cosil", "quick", omega=0.3)  # omega_opt follows omega
    assert CoDesignConfig.from_dict(printed(capsys, "--config", file)) == want
    toml = tmp_path / "c.toml"
    toml.write_text('robot = "go1"\npreset = "smoke"\nhidden_sizes = [64, 64]\n', "utf-8")
    got = CoDesignConfig.from_dict(printed(capsys, "--config", str(toml)))
    assert got == make_config("go1", preset="smoke", hidden_sizes=(64, 64))


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('{"robot": "walker", "lrr": 1}', "c.json: unknown config fields ['lrr']"),
        ('{"robot": "walker", "lr": "x"}', "c.json: lr = 'x' is not allowed; it must be of type"),
        ('{"robot": "walker", "lr": -1}', "c.json: lr = -1 is not allowed; it must be > 0"),
        ('{"robot": "walker", "hidden_sizes": {"a": 1}}', "c.json: hidden_sizes = {'a': 1}"),
        ('{"robot": "mars"}', "c.json: robot = 'mars' is not allowed"),
        ('{"robot": "walker", "method": "coadapt", "omega": 0.3}', "c.json: omega = 0.3 is not"),
        ("[1]", "c.json holds list; allowed: an object of fields"),
        ('{"robot": ', "c.json is not valid JSON"),
        ("[" * 100_000, "c.json is nested too deeply"),
        ("{}", "robot is not given"),
    ],
)
def test_a_bad_file_is_one_error_naming_the_file_and_field(
    tmp_path, capsys, monkeypatch, text, expected
) -> None:
    (tmp_path / "c.json").write_text(text, encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    # A smoke run with its cache here, should the file ever be taken: the listing below fails.
    flags = ["--preset", "smoke", "--cache-dir", str(tmp_path / "cache")]
    assert main(["train", "--config", str(tmp_path / "c.json"), *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cosil: error: ") and expected in err and err.count("\n") == 1
    assert sorted(os.listdir(tmp_path)) == ["c.json"]  # no run directory was started


def test_a_flag_error_is_not_blamed_on_the_file(tmp_path, capsys) -> None:
    file = write_json(tmp_path / "c.json", {"robot": "walker"})
    assert main(["train", "--config", file, "--lr", "-1", "--print-config"]) == 2
    assert capsys.readouterr().err == "cosil: error: lr = -1.0 is not allowed; it must be > 0\n"


def test_only_regular_files_are_read(tmp_path, capsys) -> None:
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)  # would block a plain open() for ever
    for path, expected in [(fifo, "is not a regular file"), (tmp_path, "is not a regular file")]:
        assert main(["train", "--config", str(path), "--print-config"]) == 2
        assert expected in capsys.readouterr().err
    big = tmp_path / "big.json"
    big.write_text(" " * (2 << 20) + "{}", encoding="utf-8")
    assert main(["train", "--config", str(big), "--print-config"]) == 2
    assert "bytes; allowed" in capsys.readouterr().err


def test_print_config_runs_and_creates_nothing(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    cache = tmp_path / "cache"
    got = printed(capsys, "halfcheetah", "--preset", "smoke", "--cache-dir", str(cache))
    assert got["cache_dir"] == str(cache) and os.listdir(tmp_path) == []


def test_version_and_python_m_cosil(capsys) -> None:
    assert main(["--version"]) == 0  # answered before the commands are imported
    assert capsys.readouterr().out == f"cosil {cosil.__version__}\n"
    with pytest.raises(SystemExit) as exit_:  # with another flag, argparse answers it
        main(["--robot-module", "cosil", "--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out == f"cosil {cosil.__version__}\n"
    done = subprocess.run(
        [sys.executable, "-m", "cosil", "--version"], capture_output=True, text=True, check=True
    )
    assert done.stdout == f"cosil {cosil.__version__}\n"
