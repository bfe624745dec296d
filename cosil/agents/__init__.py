"""SAC with reward-specific critics, reward normalisers and replay buffers.

The fused CoSIL update (SAIL critic step + SAC step) is one layer up, in
:mod:`cosil.imitation.cosil_update`: it uses the SAIL critic.
"""

from cosil.agents.normalizer import NormalizerConfig, NormalizerState, init_normalizer, normalize
from cosil.agents.replay import ReplayBuffer, sample_mixed
from cosil.agents.sac import (
    SACConfig,
    SACState,
    act,
    init_sac,
    policy_mean_q,
    sac_update,
    sac_update_many,
)

__all__ = [
    "NormalizerConfig",
    "NormalizerState",
    "ReplayBuffer",
    "SACConfig",
    "SACState",
    "act",
    "init_normalizer",
    "init_sac",
    "normalize",
    "policy_mean_q",
    "sac_update",
    "sac_update_many",
    "sample_mixed",
]
