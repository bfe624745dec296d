"""SAIL Wasserstein critic, imitation rewards and the demonstration set."""

from cosil.imitation.demos import Demonstrations
from cosil.imitation.sail import (
    SailConfig,
    SailState,
    init_sail,
    sail_reward,
    sail_update,
    sail_update_many,
    transitions,
)

__all__ = [
    "Demonstrations",
    "SailConfig",
    "SailState",
    "init_sail",
    "sail_reward",
    "sail_update",
    "sail_update_many",
    "transitions",
]
