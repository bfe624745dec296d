"""One episode of a robot under a policy, with a hook per transition (for buffers, updates)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cosil.envs.base import CoDesignEnv

#: ``(obs, action, reward, next_obs, terminated, feat, next_feat)``, called after every step.
TransitionHook = Callable[
    [np.ndarray, np.ndarray, float, np.ndarray, bool, np.ndarray, np.ndarray], None
]


@dataclass
class Episode:
    """What an episode leaves behind: its start observation, features and return."""

    start_obs: np.ndarray
    features: np.ndarray  # (length + 1, F): phi(s_0) ... phi(s_T)
    env_return: float
    length: int
    unstable: bool
    #: what the episode's updates did (:mod:`cosil.coadapt.diagnostics`), when it trained
    diagnostics: dict[str, float | None] = field(default_factory=dict)


def run_episode(
    env: CoDesignEnv,
    choose_action: Callable[[np.ndarray, int], np.ndarray],
    max_steps: int,
    on_transition: TransitionHook | None = None,
) -> Episode:
    """Reset (continuing the env's random stream), then step until termination or
    ``max_steps``; ``choose_action(obs, t)`` picks each action."""
    obs, info = env.reset()
    start_obs = obs.copy()
    feats = [info["features"]]
    total, unstable, t = 0.0, False, 0
    for t in range(1, max_steps + 1):  # noqa: B007  (t is the episode length afterwards)
        action = choose_action(obs, t - 1)
        next_obs, reward, terminated, _, info = env.step(action)
        total += float(reward)
        if on_transition is not None:
            on_transition(obs, action, reward, next_obs, terminated, feats[-1], info["features"])
        feats.append(info["features"])
        if terminated:
            unstable = bool(info["unstable"])
            break
        obs = next_obs
    return Episode(start_obs, np.asarray(feats, np.float32), total, t, unstable)
