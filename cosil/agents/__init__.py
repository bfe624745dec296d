"""SAC with reward-specific critics, reward normalisers and replay buffers.

The fused CoSIL update lives in :mod:`cosil.agents.cosil` (imported lazily: it depends on
:mod:`cosil.imitation`, which itself uses the networks defined here).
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


def __getattr__(name: str):
    if name in ("cosil_update", "cosil_update_many"):
        from cosil.agents import cosil

        return getattr(cosil, name)
    raise AttributeError(name)
