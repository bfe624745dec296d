"""Stand-in policies the report and video tests roll out (no trained network needed)."""

from __future__ import annotations

import numpy as np


class SinePolicy:
    """Open-loop sinusoidal gait: a stand-in for a trained policy."""

    def __init__(self, action_size: int) -> None:
        self.phase = np.linspace(0, np.pi, action_size)
        self.t = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.t += 1
        return np.sin(0.6 * self.t + self.phase)
