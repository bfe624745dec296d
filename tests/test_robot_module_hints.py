"""Every command cosil prints for a run of a robot of the user's own names its module
(``cosil --robot-module FILE ...``, ``run_exported.py ... --robot-module FILE``): pasted, it
works. A robot cosil ships gets the plain command."""

from __future__ import annotations

import dataclasses
import shlex
from pathlib import Path

import pytest
from test_report import fabricate_run

from cosil.analysis import report
from cosil.cli import export as export_cli
from cosil.cli import sizes
from cosil.envs import ROBOT_MODULES_ENV, ROBOTS, cosil_command
from cosil.runs import lifecycle
from cosil.runs.lifecycle import StoppedBySignal
from cosil.runs.rundir import RunDir
from cosil.runs.session import resume_hint
from cosil.sweep.plan import SweepSpec
from cosil.sweep.scheduler import closing_line

MODULE = "/home/u/my robots/footy.py"  # a space: the command quotes it
FLAG = f"--robot-module {shlex.quote(MODULE)}"


@pytest.fixture
def own_robot(monkeypatch: pytest.MonkeyPatch) -> str:
    """halfcheetah, as if a module of the user's had registered it (the environment stays
    cosil's, so runs of it can be fabricated and reported)."""
    entry = dataclasses.replace(ROBOTS["halfcheetah"], entry_point="cosil_robot_footy:Footy")
    monkeypatch.setitem(ROBOTS, "halfcheetah", entry)
    monkeypatch.setenv(ROBOT_MODULES_ENV, MODULE)
    return "halfcheetah"


def test_a_robot_cosil_ships_gets_the_plain_command(monkeypatch) -> None:
    monkeypatch.setenv(ROBOT_MODULES_ENV, MODULE)  # imported, but not this robot's module
    assert cosil_command("walker") == sizes.cosil_command("walker") == "cosil"
    assert resume_hint("walker") == "continue with cosil resume"
    assert export_cli.run_exported_command("out", "walker") == (
        "python examples/run_exported.py out"
    )


def test_the_reports_export_commands_name_the_module(own_robot, tmp_path) -> None:
    fabricate_run(tmp_path / "runs" / "footy-cosil", "cosil", 0, 3)
    rep = report.build_report([tmp_path / "runs"], tmp_path / "out", strips=False, videos=False)
    page = rep.index.read_text()
    assert f"cosil {FLAG.replace(chr(39), '&#39;')} export " in page
    assert "<pre>cosil export" not in page


def test_the_export_names_the_module_run_exported_takes(own_robot, monkeypatch) -> None:
    assert export_cli.run_exported_command("exp best", own_robot) == (
        f"python examples/run_exported.py 'exp best' {FLAG}"
    )
    monkeypatch.setenv(ROBOT_MODULES_ENV, f"{MODULE}:/b.py")  # it takes one flag: the variable
    assert export_cli.run_exported_command("exp", own_robot) == (
        f"{ROBOT_MODULES_ENV}='{MODULE}:/b.py' python examples/run_exported.py exp"
    )


def test_the_sweeps_figures_command_names_the_module(own_robot, tmp_path) -> None:
    spec = SweepSpec(robots=["walker", own_robot], methods=["cosil"], seeds=[0], out=tmp_path)
    assert f"figures: cosil {FLAG} report {tmp_path} --out" in closing_line(spec)
    plain = SweepSpec(robots=["walker"], methods=["cosil"], seeds=[0], out=tmp_path)
    assert f"figures: cosil report {tmp_path} --out" in closing_line(plain)


def test_the_status_files_hint_names_the_module_and_its_first_line_is_the_word(
    own_robot, tmp_path
) -> None:
    run = RunDir.create(tmp_path / "run", {"robot": own_robot})
    try:
        lifecycle._mark_stopped(run, StoppedBySignal("SIGTERM"), own_robot)
    finally:
        run.release()
    first, second = (tmp_path / "run" / "status").read_text().splitlines()
    assert first == "stopped"
    assert second.endswith(f"; continue with cosil {FLAG} resume")
    assert resume_hint(own_robot) == f"continue with cosil {FLAG} resume"


def test_a_stop_while_preparing_says_the_module(own_robot, capsys) -> None:
    code = sizes.stopped_while_preparing(StoppedBySignal("SIGTERM"), Path("r"), own_robot)
    assert code == 143
    assert capsys.readouterr().err.rstrip().endswith(f"continue with cosil {FLAG} resume r")
