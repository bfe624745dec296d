"""A robot of the user's own, as docs/robots.md ("Adding a robot") describes: registered in a
module, it trains, resumes, sweeps and reports like the paper's four; the command line imports
its module only when the user names it (``--robot-module``), never from a run directory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import hopper_robot
import pytest
from folders import made

from cosil.coadapt.presets import make_config
from cosil.envs import ROBOTS, register_robot

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "hopper_robot.py"


class TipHopper(hopper_robot.HopperEnv):
    marker_kinds = ("tip",)


def test_a_registered_robot_brings_its_episode_length_and_defaults(monkeypatch) -> None:
    monkeypatch.setitem(ROBOTS, "hopper", ROBOTS["hopper"])  # restored after the test
    register_robot("hopper", "cosil/Hopper-v0", "hopper_robot:HopperEnv", 300,
                   config={"omega": 0.3, "demos": 7})  # fmt: skip
    config = make_config("hopper", "cosil")
    assert config.schedule.max_episode_steps == 300  # the registered length, not 1000
    assert (config.sac.omega, config.imitation.demos) == (0.3, 7)
    assert config.imitation.markers == ("foot",)
    assert make_config("hopper", "coadapt").sac.omega == 0.0  # the method wins
    assert make_config("hopper", "cosil", "smoke").schedule.max_episode_steps == 25  # the size
    assert make_config("hopper", "cosil", demos=3).imitation.demos == 3  # the user's setting


def test_a_robot_without_feet_marks_all_its_kinds(monkeypatch) -> None:
    monkeypatch.setitem(ROBOTS, "tiphopper", None)
    register_robot("tiphopper", "cosil/TipHopper-v0", f"{__name__}:TipHopper", 1000)
    assert make_config("tiphopper", "cosil").imitation.markers == ("tip",)


def test_an_unregistered_robot_says_how_to_register_one() -> None:
    with pytest.raises(ValueError, match=r"robot = 'inchworm' is not allowed: .*--robot-module"):
        make_config("inchworm", "cosil")


def cosil_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "COSIL_ROBOT_MODULES"}
    return subprocess.run(
        [sys.executable, "-m", "cosil", *args], capture_output=True, text=True, cwd=cwd,
        env={**env, "CI": "true"}, timeout=600,
    )  # fmt: skip


def test_a_robot_module_trains_sweeps_resumes_and_reports(tmp_path) -> None:
    module = ["--robot-module", str(EXAMPLE)]
    cache = ["--cache-dir", str(tmp_path / "cache")]
    printed = cosil_cli(*module, "train", "hopper", "--print-config", cwd=tmp_path)
    assert printed.returncode == 0, printed.stderr
    assert json.loads(printed.stdout)["robot"] == "hopper"
    # a sweep's jobs are processes of their own: they import the module too
    sweep = ["sweep", "--robots", "hopper", "--methods", "coadapt", "--seeds", "0"]
    done = cosil_cli(*module, *sweep, "--preset", "smoke", "--out", "sw", *cache, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    run = tmp_path / "sw" / "hopper-coadapt-seed0"
    assert (run / "status").read_text().startswith("completed")
    assert json.loads((run / "config.json").read_text())["robot"] == "hopper"
    # a run directory never imports code: without the module the robot is unknown
    refused = cosil_cli("resume", str(run), "--designs", "3", cwd=tmp_path)
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert (
        "robot = 'hopper' is not allowed" in refused.stderr and "--robot-module" in refused.stderr
    )
    resumed = cosil_cli(*module, "resume", str(run), "--designs", "3", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert len((run / "designs.jsonl").read_text().splitlines()) == 4
    report = cosil_cli(*module, "report", str(run), "--out", "rep", "--no-video", cwd=tmp_path)
    assert report.returncode == 0, report.stderr[-3000:]
    page = (tmp_path / "rep" / "index.html").read_text()
    assert "thigh" in page and "leg" in page  # the design's parameter names, from the robot


def test_a_missing_robot_module_is_one_error_line(tmp_path) -> None:
    for spec, expected in (("nosuch.py", "no such file"), ("nosuch_mod", "cannot be imported")):
        result = cosil_cli("--robot-module", spec, "train", "hopper", cwd=tmp_path)
        assert result.returncode == 2 and expected in result.stderr
        assert "Traceback" not in result.stderr and made(tmp_path) == []


ONLY_IN_THE_PARENT = """
import os, sys
sys.path.insert(0, {examples!r})
import hopper_robot
from cosil.envs import register_robot
os.environ.setdefault("ONLY_PARENT_PID", str(os.getpid()))
if os.environ["ONLY_PARENT_PID"] == str(os.getpid()):  # a sweep job would not know the robot
    register_robot("parentonly", "cosil/ParentOnly-v0", "hopper_robot:HopperEnv", 1000)
"""


def test_a_job_that_refuses_its_input_is_not_retried_and_says_why(tmp_path) -> None:
    module = tmp_path / "parent_only.py"
    module.write_text(ONLY_IN_THE_PARENT.format(examples=str(EXAMPLE.parent)))
    args = ["sweep", "--robots", "parentonly", "--methods", "coadapt", "--seeds", "0",
            "--preset", "smoke", "--out", "sw", "--cache-dir", str(tmp_path / "cache")]  # fmt: skip
    done = cosil_cli("--robot-module", str(module), *args, cwd=tmp_path)
    assert done.returncode != 0
    assert "refused: robot = 'parentonly' is not allowed" in done.stdout, done.stdout[-3000:]
    assert "retrying" not in done.stdout  # the same job would refuse again
    logs = sorted(p.name for p in (tmp_path / "sw" / ".sweep" / "logs").iterdir())
    assert logs == ["prepare-parentonly-seed0.1.log"]


class MisspeltHopper(hopper_robot.HopperEnv):
    def _geometry(self, design):
        geometry = super()._geometry(design)
        kind, name, attr = next(iter(geometry))
        geometry[(kind, name + "x", attr)] = geometry.pop((kind, name, attr))
        return geometry


def test_a_misspelt_geometry_key_is_named() -> None:
    with pytest.raises(ValueError, match=r"MisspeltHopper._geometry: \('geom', 'thigh_geomx'"):
        MisspeltHopper()


#: The example's class without its root_z_qpos (a copy of its namespace: an attribute a class
#: inherits cannot be deleted from a subclass).
NoRootHopper = type(
    "NoRootHopper",
    (hopper_robot.CoDesignEnv,),
    {k: v for k, v in vars(hopper_robot.HopperEnv).items()
     if k not in ("root_z_qpos", "__init__", "__dict__", "__weakref__")},
)  # fmt: skip


class WrongLimbHopper(hopper_robot.HopperEnv):
    def _limb_lengths(self, design):
        return {"shin": 1.0}


def test_a_robot_class_missing_a_declaration_is_named_at_construction() -> None:
    with pytest.raises(ValueError, match=r"NoRootHopper: set root_z_qpos"):
        NoRootHopper(reset_noise_scale=5e-3)
    with pytest.raises(ValueError, match=r"WrongLimbHopper: markers normalise by limbs \['leg'\]"):
        WrongLimbHopper()


def test_a_refusal_is_read_from_its_log_never_through_a_link(tmp_path) -> None:
    from cosil.sweep.jobs import refusal

    log = tmp_path / "job.log"
    log.write_text("x" * 70000 + "\ncosil: error: first\nmore\ncosil: error: robot = 'a'\n")
    assert refusal(str(log)) == "robot = 'a'"  # the last one, from the log's tail
    secret = tmp_path / "secret"
    secret.write_text("cosil: error: private\n")
    (tmp_path / "planted.log").symlink_to(secret)
    assert refusal(str(tmp_path / "planted.log")) is None
    assert refusal(str(tmp_path / "missing.log")) is None


def test_a_robot_module_the_jobs_cannot_import_is_refused_before_the_sweep(tmp_path) -> None:
    (tmp_path / "myhopper.py").write_text(EXAMPLE.read_text())
    args = ["--robot-module", "myhopper", "sweep", "--robots", "hopper", "--methods", "coadapt",
            "--seeds", "0", "--preset", "smoke", "--out", "sw", "--dry-run"]  # fmt: skip
    # python -m puts the working folder on the path; a job's python -P does not
    refused = cosil_cli(*args, cwd=tmp_path)
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert "--robot-module myhopper: found at" in refused.stderr
    assert f"--robot-module {tmp_path / 'myhopper.py'}" in refused.stderr
    assert made(tmp_path) == ["myhopper.py"]
    # on the jobs' path too (PYTHONPATH is theirs as well), it is accepted
    env = {k: v for k, v in os.environ.items() if k != "COSIL_ROBOT_MODULES"}
    accepted = subprocess.run(
        [sys.executable, "-m", "cosil", *args], capture_output=True, text=True, cwd=tmp_path,
        env={**env, "CI": "true", "PYTHONPATH": str(tmp_path)}, timeout=600,
    )  # fmt: skip
    assert accepted.returncode == 0, accepted.stderr[-2000:]
