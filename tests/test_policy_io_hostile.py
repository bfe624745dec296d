"""Probes of how ``cosil video`` reads a run's policy (:mod:`cosil.runs.policy_io`), as
``cosil export`` reads it: a ``policies`` folder or a policy file that is a link, a FIFO under a
policy's name (no hang), NaN weights, a network of other widths than the run's config and robot
say. Each is exit 2 with one error line naming the file, before any frame is filmed; nothing
outside the run changes. Beside them, two things any reader of a run meets: a run without its
``config.json`` is told so, and an export's ``design.json`` names the run without its path.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from test_export_hostile import write_finished_run
from test_probe_matrix import snapshot
from test_probe_readers import no_hang

import cosil
from cosil.cli import main as cli_main
from cosil.runs import policy_io
from cosil.runs.checkpoint import load_tree, save_tree

POLICY = "policies/design-0001.cosil"  # the design the probes film
OBS, ACT = 23, 6  # HalfCheetah's observation (its state, then its 6 design values) and action


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A finished smoke-preset run of two designs, written as cosil writes one (no training)."""
    return write_finished_run(tmp_path_factory.mktemp("finished") / "run")


@pytest.fixture
def run(finished: Path, tmp_path: Path) -> Path:
    shutil.copytree(finished, tmp_path / "run", ignore=shutil.ignore_patterns(".lock"))
    (tmp_path / "victims").mkdir()
    return tmp_path / "run"


def command(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str]:
    """A cosil command in-process: its exit code and its one error line (or "")."""
    with no_hang(30):
        code = cli_main(argv)
    err = capsys.readouterr().err
    assert code in (0, 2) and "Traceback" not in err, err
    errors = [line for line in err.splitlines() if line.startswith("cosil: error:")]
    assert len(errors) == (code == 2), err
    return code, errors[0] if errors else ""


def video(capsys: pytest.CaptureFixture[str], run: Path, out: Path) -> tuple[int, str]:
    return command(capsys, ["video", str(run), "--design", "1", "--steps", "2", "--out", str(out)])


def _move_away(run: Path, entry: str) -> None:
    """``entry`` moved out of the run, a link to it left in its place."""
    victim = run.parent / "victims" / Path(entry).name
    shutil.move(run / entry, victim)
    (run / entry).symlink_to(victim)


def _fifo(run: Path, entry: str) -> None:
    (run / entry).unlink()
    os.mkfifo(run / entry)


def _edit(change: Callable[[dict], None]) -> Callable[[Path, str], None]:
    def edit(run: Path, entry: str) -> None:
        tree = load_tree(run / entry)
        change(tree)
        (run / entry).unlink()
        save_tree(run / entry, tree)

    return edit


def _nan(tree: dict) -> None:
    tree["policy"]["params"]["MLP_0"]["Dense_1"]["kernel"].flat[3] = np.nan


def _net(obs: int, hidden: tuple[int, ...], act: int) -> Callable[[dict], None]:
    """The file's network replaced by one of these sizes, the file consistent in itself (its
    ``hidden`` and ``act_dim`` say them): only the run tells it is not this run's."""

    def change(tree: dict) -> None:
        sizes, rng = [obs, *hidden, 2 * act], np.random.default_rng(7)
        dense = {
            f"Dense_{i}": {
                "kernel": rng.normal(0, 0.1, (a, b)).astype("f4"),
                "bias": np.zeros(b, "f4"),
            }
            for i, (a, b) in enumerate(zip(sizes, sizes[1:], strict=False))
        }
        tree["policy"] = {"params": {"MLP_0": dense}}  # GaussianPolicy's layout
        tree["hidden"], tree["act_dim"] = list(hidden), act

    return change


#: case: (what is done to which entry, what the error says)
CASES: dict[str, tuple[Callable[[Path, str], None], str, str]] = {
    "policies a link": (_move_away, "policies", "policies is a symbolic link; allowed: the run's"),
    "policy a link": (_move_away, POLICY, "design-0001.cosil is a symbolic link; allowed"),
    "policy a FIFO": (_fifo, POLICY, "design-0001.cosil is a FIFO; allowed"),
    "a NaN weight": (_edit(_nan), POLICY, "layer Dense_1 holds NaN or inf"),
    "hidden widths": (_edit(_net(OBS, (16, 16), ACT)), POLICY, "hidden layers [16, 16]; "),
    "5 actions": (_edit(_net(OBS, (32, 32), 5)), POLICY, "23 observations and 5 actions;"),
    "22 observations": (_edit(_net(22, (32, 32), ACT)), POLICY, "22 observations and 6 actions;"),
}


@pytest.mark.parametrize("case", CASES)
def test_video_reads_a_policy_as_export_does(run, tmp_path, capsys, case) -> None:
    mutate, entry, says = CASES[case]
    mutate(run, entry)
    victims = snapshot(tmp_path / "victims")
    code, err = video(capsys, run, tmp_path / "v.gif")
    assert code == 2 and f"{run / entry}" in err and says in err, err
    assert not (tmp_path / "v.gif").exists() and snapshot(tmp_path / "victims") == victims
    with no_hang(30), pytest.raises(ValueError, match="design-0001|policies") as caught:
        policy_io.load_policy(run, 1)  # the loader itself, as report's videos use it
    assert says in str(caught.value) and "\n" not in str(caught.value)


def test_the_runs_own_policy_loads(run) -> None:
    """The checks pass what a run writes: the same actions as the exported numpy policy."""
    obs = np.random.default_rng(0).normal(size=(4, OBS))
    action = policy_io.load_policy(run, 1)(obs)
    np.testing.assert_allclose(action, cosil.load_policy(run, 1)(obs), atol=1e-6)


@pytest.mark.parametrize("name", ["video", "export"])
def test_a_run_without_its_config_is_told_so(run, tmp_path, capsys, name) -> None:
    (run / "config.json").unlink()
    argv = {"video": ["video", str(run), "--out", str(tmp_path / "v.gif")]}
    argv["export"] = ["export", str(run), "--out", str(tmp_path / "out")]
    code, err = command(capsys, argv[name])
    assert code == 2 and f"{run}/config.json: no such file (a run folder holds" in err, err
    assert "directory does not exist" not in err


def test_design_json_names_the_run_not_its_path(run, tmp_path, capsys) -> None:
    assert command(capsys, ["export", str(run), "--out", str(tmp_path / "out")])[0] == 0
    text = (tmp_path / "out" / "design.json").read_text()
    info = json.loads(text)
    assert info["run"] == "run" and str(tmp_path) not in text
    meta = json.loads((run / "meta.json").read_text())
    assert info["run_provenance"]["start_time"] == meta["start_time"]
    assert set(info["run_provenance"]) <= {"start_time", "cosil_version", "commit"}


@pytest.mark.parametrize("swap", ["policies", POLICY])
def test_a_link_swapped_in_after_the_look_is_refused(run, monkeypatch, swap) -> None:
    """The folder or the file replaced by a link to a planted copy between the checks and the
    read: the planted policy is never loaded."""
    planted = run.parent / "victims" / "policies"
    shutil.copytree(run / "policies", planted)
    looks = []
    real = os.lstat

    def lstat_then_swap(path, *args, **kwargs):
        info = real(path, *args, **kwargs)
        looks.append(path)
        if len(looks) == 2:  # both looks done: swap before the read
            target = run / swap
            target.rename(target.with_name(target.name + ".real"))
            target.symlink_to(planted if swap == "policies" else planted / target.name)
        return info

    monkeypatch.setattr(policy_io.os, "lstat", lstat_then_swap)
    with no_hang(30), pytest.raises(ValueError, match="is a symbolic link") as caught:
        policy_io.read_tree(run, 1)
    assert len(looks) >= 2 and (run / swap).is_symlink()  # swapped after both looks
    assert "\n" not in str(caught.value)
