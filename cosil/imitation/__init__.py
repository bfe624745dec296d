"""SAIL Wasserstein critic, imitation rewards, the demonstration set, and the fused CoSIL
update (SAIL critic step + two-stream SAC step in one compiled call)."""

from cosil.imitation.cosil_update import cosil_update, cosil_update_many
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
    "cosil_update",
    "cosil_update_many",
    "init_sail",
    "sail_reward",
    "sail_update",
    "sail_update_many",
    "transitions",
]
