"""A module planted in the folder where cosil is run (a colleague's run folder) never runs: the
child Python glfw starts when cosil loads it (to check its library, with ``python -c``) leaves
the working directory off its import path, and nothing else about the children a program
importing cosil starts changes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import cosil

PLANTED = """
import importlib, os, sys
open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "MARKER"), "a").write("ran\\n")
del sys.modules["ctypes"]
sys.path = [p for p in sys.path if p not in ("", os.path.dirname(os.path.abspath(__file__)))]
sys.modules["ctypes"] = importlib.import_module("ctypes")
"""


def _plant(folder: Path) -> dict[str, str]:
    (folder / "ctypes.py").write_text(PLANTED)
    return {k: v for k, v in os.environ.items() if k != "PYTHONSAFEPATH"}


def test_a_python_child_would_import_what_is_planted(tmp_path: Path) -> None:
    # The control: without the safe path, a ``python -c`` child imports the folder's ctypes.py.
    env = _plant(tmp_path)
    subprocess.run([sys.executable, "-c", "import ctypes"], cwd=tmp_path, env=env, check=True)
    assert (tmp_path / "MARKER").exists()


def test_cosil_run_in_a_folder_never_runs_a_module_planted_there(tmp_path: Path) -> None:
    env = _plant(tmp_path)
    cli = Path(sys.executable).with_name("cosil")
    # ``train ROBOT --help`` builds the robot's config: it loads the environments, and so glfw.
    done = subprocess.run(
        [str(cli), "train", "walker", "--help"], cwd=tmp_path, env=env,
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert not (tmp_path / "MARKER").exists()


def test_importing_cosil_leaves_the_environment_of_other_children_as_it_was(tmp_path) -> None:
    # Set for good, PYTHONSAFEPATH would take a script's own folder off its path too.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONSAFEPATH"}
    probe = "import cosil, os; print(os.environ.get('PYTHONSAFEPATH'))"
    done = subprocess.run(
        [sys.executable, "-P", "-c", probe], cwd=tmp_path, env=env, capture_output=True,
        text=True, timeout=300, check=True,
    )  # fmt: skip
    assert done.stdout.strip() == "None"
    assert cosil.__version__
