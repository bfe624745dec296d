"""Design-parameterised robots, registered with Gymnasium on ``import cosil``.

Adding a robot: subclass :class:`cosil.envs.base.CoDesignEnv` in one module (model builder over
``MjSpec``, design space, markers, reward) and call :func:`register_robot`; see
``examples/hopper_robot.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym

from cosil.envs.base import CoDesignEnv, Marker


@dataclass(frozen=True)
class RobotEntry:
    """A registered robot: its short name, Gymnasium id and episode length."""

    name: str
    env_id: str
    entry_point: str
    max_episode_steps: int


#: Registered robots by short name (``halfcheetah``, ``walker``, ``humanoid``, ...).
ROBOTS: dict[str, RobotEntry] = {}


def register_robot(name: str, env_id: str, entry_point: str, max_episode_steps: int) -> None:
    """Register a robot under a short name and a Gymnasium id (idempotent)."""
    ROBOTS[name] = RobotEntry(name, env_id, entry_point, max_episode_steps)
    if env_id not in gym.registry:
        gym.register(id=env_id, entry_point=entry_point, max_episode_steps=max_episode_steps)


def make(robot: str, **kwargs) -> gym.Env:
    """``gymnasium.make`` by short robot name, with a clear error for unknown names."""
    if robot not in ROBOTS:
        raise ValueError(f"robot={robot!r} is not registered; choose one of {sorted(ROBOTS)}")
    return gym.make(ROBOTS[robot].env_id, **kwargs)


# Episode lengths of Appendix C and F (Go1: 600 steps).
register_robot("halfcheetah", "cosil/HalfCheetah-v0", "cosil.envs.halfcheetah:HalfCheetahEnv", 1000)
register_robot("walker", "cosil/Walker-v0", "cosil.envs.walker:WalkerEnv", 1000)
register_robot("humanoid", "cosil/Humanoid-v0", "cosil.envs.humanoid:HumanoidEnv", 1000)
register_robot("go1", "cosil/Go1-v0", "cosil.envs.go1:Go1Env", 600)

__all__ = ["ROBOTS", "CoDesignEnv", "Marker", "RobotEntry", "make", "register_robot"]
