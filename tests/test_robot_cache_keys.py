"""A robot of the user's own gets new cache entries when its code or model changes: cosil's
version covers cosil's robots, never a module the user edits between runs (a changed reward
reusing the old reward's cached bootstrap would be a silently wrong run)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from cosil.coadapt.presets import make_config
from cosil.runs.cache import bootstrap_dir, robot_digest

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "hopper_robot.py"

KEYS = """
import sys
from cosil.envs import import_robot_modules
from cosil.coadapt.presets import make_config
from cosil.runs.cache import bootstrap_dir, expert_cache_path
import_robot_modules([sys.argv[1]])
config = make_config("hopper", "coadapt", "smoke", cache_dir=sys.argv[2])
print(bootstrap_dir(config).name, expert_cache_path(config).name)
"""


def _keys(module: Path, cache: Path) -> list[str]:
    env = {k: v for k, v in os.environ.items() if k != "COSIL_ROBOT_MODULES"}
    done = subprocess.run(
        [sys.executable, "-P", "-c", KEYS, str(module), str(cache)],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.split()


def test_cosils_own_robots_are_keyed_by_cosils_version_alone(tmp_path: Path) -> None:
    assert robot_digest("walker") is None and robot_digest("go1") is None
    config = make_config("walker", "coadapt", "smoke", cache_dir=str(tmp_path))
    assert bootstrap_dir(config).name.startswith("walker-seed0-")


def test_editing_a_robot_module_changes_its_cache_keys(tmp_path: Path) -> None:
    module = tmp_path / "my_hopper.py"
    source = EXAMPLE.read_text()
    module.write_text(source)
    first = _keys(module, tmp_path / "cache")
    assert first == _keys(module, tmp_path / "cache")  # the same code: the same entries
    # another reward (the same config fields): neither the expert nor the bootstrap is reused
    assert "return velocity + 1.0 - ctrl" in source
    module.write_text(source.replace("return velocity + 1.0 - ctrl", "return 2 * velocity - ctrl"))
    reward = _keys(module, tmp_path / "cache")
    assert reward[0] != first[0] and reward[1] != first[1]
    # another stock model (a site moved): the model's MJCF is in the digest too
    assert "pos=[-0.065, 0, 0.1]" in source
    module.write_text(source.replace("pos=[-0.065, 0, 0.1]", "pos=[-0.06, 0, 0.1]"))
    assert _keys(module, tmp_path / "cache")[0] not in (first[0], reward[0])
