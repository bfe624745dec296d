"""`cosil train --config FILE` with other preset layers on the command line (rebase), the file's
machine-bound cache_dir, and train's short usage errors."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from cosil.cli import main
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.fields import is_nested_tuple, leaves
from cosil.coadapt.presets import LAYERS, make_config, rebase

STUDY = Path(__file__).parents[1] / "docs/results/walker-cosil-coadapt/runs"
#: Customisations no preset layer sets: they must survive every rebase.
CUSTOM = {"lr": 1e-3, "pso_c1": 0.7, "seed": 2}


def resolved(capsys, *argv: str) -> tuple[dict, str]:
    """The printed config of ``cosil train ARGV --print-config`` and its stderr."""
    assert main(["train", *argv, "--print-config"]) == 0
    out, err = capsys.readouterr()
    return json.loads(out), err


def write_json(path: Path, values: dict) -> str:
    path.write_text(json.dumps(values, default=list), encoding="utf-8")
    return str(path)


def as_json(config: CoDesignConfig) -> dict:
    return json.loads(json.dumps(config.to_dict()))


@pytest.mark.parametrize(
    ("argv", "layers"),
    [
        (("--method", "coadapt"), {"method": "coadapt"}),
        (("--method", "coil"), {"method": "coil"}),
        (("--method", "cosil-no-update"), {"method": "cosil-no-update"}),
        (("--preset", "smoke"), {"preset": "smoke"}),
        (("--preset", "quick"), {"preset": "quick"}),
        (("--reward-scale", "authors"), {"reward_scale": "authors"}),
        (("halfcheetah",), {"robot": "halfcheetah"}),
        (("humanoid",), {"robot": "humanoid"}),  # markers foot, hand
        (("go1", "--preset", "quick"), {"robot": "go1", "preset": "quick"}),  # size x robot
        (
            ("humanoid", "--method", "coil", "--preset", "smoke", "--reward-scale", "authors"),
            {"robot": "humanoid", "method": "coil", "preset": "smoke", "reward_scale": "authors"},
        ),
    ],
)
def test_a_changed_layer_rebases_a_full_config_json(tmp_path, capsys, argv, layers) -> None:
    """The file's config with other layers is what those layers with the same customisations
    give from scratch: what the layer implies changes, the customisations stay."""
    file = write_json(tmp_path / "config.json", make_config("walker", **CUSTOM).to_dict())
    got, err = resolved(capsys, *argv, "--config", file)
    want = make_config(**({"robot": "walker"} | layers), **CUSTOM)
    assert got == as_json(want)
    assert got["lr"] == 1e-3 and got["pso_c1"] == 0.7 and got["seed"] == 2
    assert err.startswith(f"cosil: {file} rebased (") and err.count("\n") == 1
    # and back: the rebased config moved onto the file's layers is the file's config again
    home = {"robot": "walker", "method": "cosil", "preset": "paper", "reward_scale": "paper"}
    back = rebase(CoDesignConfig.from_dict(got).to_dict(), **home)
    assert back == make_config("walker", **CUSTOM).to_dict()


def test_the_study_cosil_run_rebased_to_each_method_is_that_methods_run(capsys) -> None:
    """The Walker study's runs (a customised paper config: designs 5, 30 episodes, ...):
    ``--config cosil-run/config.json --method M`` gives run M's config.json."""
    cosil = STUDY / "main/walker-cosil-seed0/config.json"
    for method, run in [
        ("coadapt", "main/walker-coadapt-seed0"),
        ("coil", "ablation/walker-coil-seed0"),
    ]:
        got, err = resolved(capsys, "--config", str(cosil), "--method", method)
        want = json.loads((STUDY / run / "config.json").read_text())
        assert want.pop("cache_dir") == "/root/studies/walker/cache"  # another machine's
        # (fields newer than the study, design_sequence, at their defaults)
        assert got == as_json(CoDesignConfig.from_dict(want)), method
        assert f"rebased (method cosil -> {method})" in err
    got, _ = resolved(capsys, "--config", str(cosil), "--method", "cosil-no-update")
    want = json.loads(cosil.read_text()) | {"method": "cosil-no-update", "update_demos": False}
    assert got == as_json(CoDesignConfig.from_dict(want | {"cache_dir": ""}))


def test_a_customised_field_keeps_its_value_unless_the_changed_layer_sets_it(
    tmp_path, capsys
) -> None:
    config = make_config("walker", omega=0.3, episodes_per_design=30)
    file = write_json(tmp_path / "c.json", config.to_dict())
    got, _ = resolved(capsys, "--config", file, "--preset", "smoke")  # smoke sets neither...
    assert (got["omega"], got["omega_opt"]) == (0.3, 0.3)
    assert got["episodes_per_design"] == 3  # ... but its size: smoke's
    got, _ = resolved(capsys, "--config", file, "--method", "coadapt")
    assert (got["omega"], got["omega_opt"], got["episodes_per_design"]) == (0.0, 0.0, 30)
    got, _ = resolved(capsys, "--config", file, "halfcheetah")
    assert (got["omega"], got["episodes_per_design"], got["demos"]) == (0.1, 100, 10)


def test_the_files_own_layers_on_the_command_line_change_nothing(tmp_path, capsys) -> None:
    config = make_config("walker", "coil", "quick", omega_opt=0.5, reward_scale="authors")
    file = write_json(tmp_path / "c.json", config.to_dict())
    argv = ("walker", "--method", "coil", "--preset", "quick", "--reward-scale", "authors")
    got, err = resolved(capsys, *argv, "--config", file)
    assert got == as_json(config) and err == ""


def test_flags_win_over_the_rebase(tmp_path, capsys) -> None:
    file = write_json(tmp_path / "c.json", make_config("walker").to_dict())
    got, _ = resolved(capsys, "--config", file, "--preset", "smoke", "--pso-particles", "50")
    assert got == as_json(make_config("walker", preset="smoke", pso_particles=50))
    got, _ = resolved(capsys, "--config", file, "--method", "coil", "--omega-opt", "0.5")
    assert (got["omega"], got["omega_opt"]) == (1.0, 0.5)


def test_omega_opt_follows_omega_on_top_of_a_file(tmp_path, capsys) -> None:
    file = write_json(tmp_path / "c.json", make_config("walker", lr=1e-3).to_dict())
    got, _ = resolved(capsys, "--config", file, "--omega", "0.3")
    assert got == as_json(make_config("walker", lr=1e-3, omega=0.3))  # omega_opt 0.3 too
    got, _ = resolved(capsys, "--config", file, "--omega", "0.3", "--omega-opt", "0.1")
    assert (got["omega"], got["omega_opt"]) == (0.3, 0.1)
    # a file that set omega_opt apart from omega keeps it
    apart = write_json(tmp_path / "apart.json", make_config("walker", omega_opt=0.5).to_dict())
    got, _ = resolved(capsys, "--config", apart, "--omega", "0.3")
    assert (got["omega"], got["omega_opt"]) == (0.3, 0.5)


def test_a_partial_file_with_other_layers(tmp_path, capsys) -> None:
    """Fields a partial file leaves out take the new layers' presets, as before; those it sets
    are rebased like a full file's."""
    file = write_json(tmp_path / "c.json", {"robot": "walker", "lr": 1e-3})
    got, _ = resolved(capsys, "--config", file, "--method", "coadapt", "--preset", "smoke")
    assert got == as_json(make_config("walker", "coadapt", "smoke", lr=1e-3))
    file = write_json(tmp_path / "o.json", {"robot": "walker", "preset": "quick", "omega": 0.3})
    got, _ = resolved(capsys, "--config", file, "--preset", "smoke")
    assert got == as_json(make_config("walker", "cosil", "smoke", omega=0.3))
    got, _ = resolved(capsys, "--config", file, "--method", "coil")  # coil implies omega 1
    assert got == as_json(make_config("walker", "coil", "quick"))


def test_rebase_is_the_identity_without_a_change_and_refuses_unknown_layers() -> None:
    values = make_config("go1", "coil", "smoke", lr=0.01).to_dict()
    assert rebase(values) == values == rebase(values, **{k: values[k] for k in LAYERS})
    with pytest.raises(ValueError, match=r"\['lr'\] are no preset layers"):
        rebase(values, lr="0.1")


def test_the_files_cache_dir_is_not_taken(tmp_path, capsys, monkeypatch) -> None:
    """A colleague's config.json names their machine's cache: train uses this machine's
    default (or --cache-dir), and never creates theirs."""
    theirs = tmp_path / "colleague" / "cache"
    config = make_config("walker", "coadapt", "smoke", cache_dir=str(theirs))
    file = write_json(tmp_path / "config.json", config.to_dict())
    got, err = resolved(capsys, "--config", file)
    assert got == as_json(config.replace(cache_dir=""))
    assert err == (
        f"cosil: {file}: cache_dir {str(theirs)!r} is not used (a path of the machine that ran "
        "it); the default applies (--cache-dir sets one)\n"
    )
    mine = str(tmp_path / "mine")
    got, err = resolved(capsys, "--config", file, "--cache-dir", mine)
    assert got["cache_dir"] == mine and err == ""

    # train itself: the default cache is prepared, theirs is not touched
    import cosil.runs.lifecycle as lifecycle

    def stop(*_args, **_kwargs):
        raise ValueError("stopped before the run directory")

    monkeypatch.setattr(lifecycle.RunDir, "create", stop)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    out = str(tmp_path / "run")
    assert main(["train", "--config", file, "--out", out]) == 2
    assert "stopped before the run directory" in capsys.readouterr().err
    assert (tmp_path / "xdg" / "cosil").is_dir() and not (tmp_path / "colleague").exists()


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["walkr"], "'walkr'"),
        (["walker", "--method", "cosill"], "'cosill'"),
        (["walker", "--seed", "x"], "'x'"),
        (["walker", "--pso-particles", "many"], "'many'"),
    ],
)
def test_an_argument_error_is_short_and_names_the_value(capsys, argv, named) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["train", *argv])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and named in err
    assert err.startswith("usage: cosil train [ROBOT] [--method M]") and err.count("\n") <= 3
    assert "cosil train: error: " in err


def test_train_help_still_lists_every_flag(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--help"])
    out = capsys.readouterr().out
    assert exit_.value.code == 0 and out.startswith("usage: cosil train [ROBOT]")
    own = ("--method", "--seed", "--preset", "--config", "--print-config", "--design-sequence")
    for flag in own:
        assert f"  {flag} " in out, flag
    for leaf in leaves(CoDesignConfig):
        if leaf.name not in ("robot", "method", "seed", "preset") and not is_nested_tuple(
            leaf.kind
        ):
            assert f"--{leaf.name.replace('_', '-')}" in out, leaf.name
    assert "rebase" in out and "cache_dir is not used" in " ".join(out.split())


def test_no_run_directory_for_a_rebase_error(tmp_path, capsys, monkeypatch) -> None:
    """A rebase that ends in an invalid config (a walker sequence on halfcheetah) fails before
    any directory, naming the field."""
    sequence = ((0.3, 0.6, 0.5, 0.25),) * 2
    config = make_config("walker", "cosil", "smoke", design_sequence=sequence)
    file = write_json(tmp_path / "c.json", config.to_dict())
    monkeypatch.chdir(tmp_path)
    assert main(["train", "halfcheetah", "--config", file]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cosil: error: design_sequence[0] = [0.3, 0.6, 0.5, 0.25] is not")
    assert err.count("\n") == 1 and os.listdir(tmp_path) == ["c.json"]
