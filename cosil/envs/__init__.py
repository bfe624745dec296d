"""Design-parameterised robots, registered with Gymnasium on ``import cosil``.

Adding a robot: subclass :class:`cosil.envs.base.CoDesignEnv` in one module (model builder over
``MjSpec``, design space, markers, reward) and call :func:`register_robot`; see
``examples/hopper_robot.py``. The command line imports such a module when asked
(``cosil --robot-module FILE_OR_MODULE``, or ``$COSIL_ROBOT_MODULES``): the user names it,
never a run directory or a config.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

from cosil.envs.base import CoDesignEnv, Marker

#: Robot modules every cosil command (and every sweep job it starts) imports first: paths of
#: ``.py`` files or importable module names, separated by ``os.pathsep``.
ROBOT_MODULES_ENV = "COSIL_ROBOT_MODULES"


@dataclass(frozen=True)
class RobotEntry:
    """A registered robot: its short name, Gymnasium id, episode length and the config
    defaults it brings (flat field names: ``omega``, ``demos``, ``markers``, ...)."""

    name: str
    env_id: str
    entry_point: str
    max_episode_steps: int
    config: Mapping[str, Any] = field(default_factory=dict)


#: Registered robots by short name (``halfcheetah``, ``walker``, ``humanoid``, ...).
ROBOTS: dict[str, RobotEntry] = {}


def register_robot(
    name: str,
    env_id: str,
    entry_point: str,
    max_episode_steps: int,
    *,
    config: Mapping[str, Any] | None = None,
) -> None:
    """Register a robot under a short name and a Gymnasium id (idempotent). ``config``: its
    defaults for a co-design run (flat config field names, e.g. ``{"omega": 0.2, "demos":
    20}``), below the method, size preset and user's settings; the episode length is
    ``max_episode_steps`` unless ``config`` sets it."""
    ROBOTS[name] = RobotEntry(name, env_id, entry_point, max_episode_steps, dict(config or {}))
    if env_id not in gym.registry:
        gym.register(id=env_id, entry_point=entry_point, max_episode_steps=max_episode_steps)


def make(robot: str, **kwargs) -> gym.Env:
    """``gymnasium.make`` by short robot name, with a clear error for unknown names."""
    if robot not in ROBOTS:
        raise ValueError(unknown_robot(robot))
    return gym.make(ROBOTS[robot].env_id, **kwargs)


def unknown_robot(robot: str) -> str:
    """What to say of a robot name nothing registered."""
    return (
        f"robot = {robot!r} is not allowed: no robot of that name is registered; choose one "
        f"of {sorted(ROBOTS)}, or register yours (cosil --robot-module FILE_OR_MODULE: the "
        "module that calls cosil.envs.register_robot)"
    )


def import_robot_modules(specs: Sequence[str] = ()) -> list[str]:
    """Import the robot modules ``specs`` and those in ``$COSIL_ROBOT_MODULES`` (each a path
    to a ``.py`` file or a module name), so that they register their robots; record them all
    in the variable for the processes this one starts. Returns what it imported."""
    listed = [m for m in os.environ.get(ROBOT_MODULES_ENV, "").split(os.pathsep) if m]
    wanted = list(dict.fromkeys([*listed, *(_absolute(s) for s in specs)]))
    for spec in wanted:
        _import_one(spec)
    if wanted:
        os.environ[ROBOT_MODULES_ENV] = os.pathsep.join(wanted)
    return wanted


def _absolute(spec: str) -> str:
    return os.path.abspath(spec) if spec.endswith(".py") else spec


def _import_one(spec: str) -> None:
    if not spec.endswith(".py"):
        try:
            importlib.import_module(spec)
        except ImportError as exc:
            raise ValueError(f"robot module {spec!r} cannot be imported: {exc}") from None
        return
    path = Path(spec)
    if not path.is_file():
        raise ValueError(f"robot module {spec}: no such file")
    name = f"cosil_robot_{path.stem}"
    if name in sys.modules:
        return
    module_spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module  # the entry point "cosil_robot_STEM:Class" resolves to it
    try:
        module_spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise


# Episode lengths of Appendix C and F (Go1: 600 steps).
register_robot("halfcheetah", "cosil/HalfCheetah-v0", "cosil.envs.halfcheetah:HalfCheetahEnv", 1000)
register_robot("walker", "cosil/Walker-v0", "cosil.envs.walker:WalkerEnv", 1000)
register_robot("humanoid", "cosil/Humanoid-v0", "cosil.envs.humanoid:HumanoidEnv", 1000)
register_robot("go1", "cosil/Go1-v0", "cosil.envs.go1:Go1Env", 600)

__all__ = [
    "ROBOTS",
    "ROBOT_MODULES_ENV",
    "CoDesignEnv",
    "Marker",
    "RobotEntry",
    "import_robot_modules",
    "make",
    "register_robot",
    "unknown_robot",
]
