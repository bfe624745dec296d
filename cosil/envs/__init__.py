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
import shlex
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
    in the variable for the processes this one starts. Returns what it imported. ValueError,
    naming the flag and the module, for one that cannot be imported or registers no robot."""
    listed = [m for m in os.environ.get(ROBOT_MODULES_ENV, "").split(os.pathsep) if m]
    flags = {**{m: f"${ROBOT_MODULES_ENV} {m}" for m in listed},
             **{_absolute(s): f"--robot-module {s}" for s in specs}}  # fmt: skip
    wanted = list(flags)
    for spec in wanted:
        before = dict(ROBOTS)
        if _import_one(spec, flags[spec]):
            _check_registered(flags[spec], before, spec)
    if wanted:
        os.environ[ROBOT_MODULES_ENV] = os.pathsep.join(wanted)
    return wanted


def _absolute(spec: str) -> str:
    return os.path.abspath(spec) if spec.endswith(".py") else spec


def _import_one(spec: str, flag: str) -> bool:
    """Import one robot module; False if it was imported before (it registers nothing now)."""
    if not spec.endswith(".py"):
        return _import_name(spec, flag)
    path = Path(spec)
    if not path.is_file():
        raise ValueError(f"{flag}: no such file; allowed: a .py file or a module name")
    name = f"cosil_robot_{path.stem}"
    if name in sys.modules:
        return False
    module_spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module  # the entry point "cosil_robot_STEM:Class" resolves to it
    try:
        module_spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return True


def _import_name(spec: str, flag: str) -> bool:
    """Import a robot module by its name, or ValueError saying what to name instead."""
    file = Path(f"{spec}.py")
    if not all(part.isidentifier() for part in spec.split(".")):
        hint = f" (--robot-module {spec}.py)" if file.is_file() else ""
        raise ValueError(
            f"{flag} is neither a .py file nor a module name; to import a file, name the .py "
            f"file{hint}; allowed: a path ending in .py or a dotted module name"
        )
    if spec in sys.modules:
        return False
    try:
        importlib.import_module(spec)
    except ImportError as exc:
        hint = ""
        if getattr(exc, "name", None) == spec and file.is_file():  # the console script's case
            hint = (
                f"; {file} is in the working folder, which is not on Python's path: "
                f"--robot-module ./{file}"
            )
        raise ValueError(f"{flag}: the robot module cannot be imported: {exc}{hint}") from None
    return True


def _check_registered(flag: str, before: dict[str, RobotEntry], module: str) -> None:
    """ValueError unless the module just imported registered a robot whose entry point this
    process (and gym.make in it) can import."""
    new = [e for n, e in ROBOTS.items() if before.get(n) is not e]
    if not new:
        raise ValueError(
            f"{flag}: the module registered no robot; it must call cosil.envs.register_robot("
            f'NAME, ENV_ID, f"{{__name__}}:YourEnv", MAX_EPISODE_STEPS) (robots registered: '
            f"{sorted(ROBOTS)})"
        )
    for entry in new:
        target = entry.entry_point.partition(":")[0]
        try:
            found = importlib.util.find_spec(target) is not None
        except (ImportError, ValueError):  # a missing parent package; a module without a spec
            found = False
        if not found:
            raise ValueError(
                f"{flag}: robot {entry.name!r} has entry point {entry.entry_point!r}, whose "
                f"module {target!r} cannot be imported; register it with "
                f'f"{{__name__}}:CLASS" (a module loaded from a file is named cosil_robot_STEM)'
            )


def robot_modules(*robots: str | None) -> list[str]:
    """The modules a later command about ``robots`` must import: none for robots cosil ships,
    else all this process imported (``$COSIL_ROBOT_MODULES``, absolute paths)."""
    entries = [ROBOTS.get(r or "") for r in robots]
    if not any(e is not None and not e.entry_point.startswith("cosil.") for e in entries):
        return []
    return [m for m in os.environ.get(ROBOT_MODULES_ENV, "").split(os.pathsep) if m]


def cosil_command(*robots: str | None) -> str:
    """``cosil`` as a printed command must spell it for ``robots``: with their modules."""
    flags = (f"--robot-module {shlex.quote(m)}" for m in robot_modules(*robots))
    return " ".join(["cosil", *flags])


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
    "cosil_command",
    "import_robot_modules",
    "make",
    "register_robot",
    "robot_modules",
    "unknown_robot",
]
