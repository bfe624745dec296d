"""The demonstration set D of whole episodes and its replacement heuristic (paper Sec. 3.6)."""

from __future__ import annotations

from collections.abc import Sequence

import jax
import numpy as np
from flax import struct

from cosil.agents.transfer import to_device


@struct.dataclass
class DeviceDemos:
    """D's transitions on the device, padded to a fixed number of rows (one compiled shape
    however long the episodes are); the first ``count`` rows are real."""

    feat: jax.Array
    next_feat: jax.Array
    count: jax.Array


def sample_demos(demos: DeviceDemos, key: jax.Array, shape: tuple[int, ...]) -> dict:
    """Uniform expert transitions {feat, next_feat} with leading ``shape`` (call inside jit)."""
    idx = jax.random.randint(key, shape, 0, demos.count)
    return {"feat": demos.feat[idx], "next_feat": demos.next_feat[idx]}


class Demonstrations:
    """N episodes of features (each (T_i, F)) with their env returns; N stays fixed.

    Transition arrays (phi(s_t), phi(s_t+1)) within each episode are precomputed so expert
    batches are one fancy index.
    """

    def __init__(self, episodes: Sequence[np.ndarray], returns: Sequence[float]) -> None:
        if len(episodes) == 0:
            raise ValueError("Demonstrations: episodes is empty; need at least one")
        if len(episodes) != len(returns):
            raise ValueError(f"Demonstrations: {len(episodes)} episodes but {len(returns)} returns")
        eps = [np.asarray(e, np.float32) for e in episodes]
        dims = {e.shape[1] if e.ndim == 2 else -1 for e in eps}
        if len(dims) != 1 or -1 in dims:
            raise ValueError(f"Demonstrations: episodes must be (T_i, F) with one F; got {dims}")
        if any(len(e) < 2 for e in eps):
            raise ValueError("Demonstrations: every episode needs at least 2 states")
        self.feat_dim = int(next(iter(dims)))
        self.episodes: list[np.ndarray] = eps
        self.returns = np.asarray(returns, np.float64)
        self._build()

    def __len__(self) -> int:
        return len(self.episodes)

    def _build(self) -> None:
        self._feat = np.concatenate([e[:-1] for e in self.episodes])
        self._next = np.concatenate([e[1:] for e in self.episodes])
        self._device: DeviceDemos | None = None

    def on_device(self, rows: int) -> DeviceDemos:
        """The transitions as :class:`DeviceDemos` padded to ``rows`` (made once per change)."""
        m = len(self._feat)
        if m > rows:
            raise ValueError(f"Demonstrations: {m} transitions do not fit in {rows} rows")
        if self._device is None or self._device.feat.shape[0] != rows:
            pad = ((0, rows - m), (0, 0))
            self._device = DeviceDemos(
                to_device(np.pad(self._feat, pad)),
                to_device(np.pad(self._next, pad)),
                to_device(np.int32(m)),
            )
        return self._device

    def transitions(self) -> tuple[np.ndarray, np.ndarray]:
        """All (phi(s_t), phi(s_t+1)) pairs, shapes (M, F) and (M, F)."""
        return self._feat, self._next

    def sample(
        self, rng: np.random.Generator, batch_size: int, k: int | None = None
    ) -> dict[str, np.ndarray]:
        """Uniform expert batch {feat, next_feat}; with k, stacked as (k, batch_size, F)."""
        shape = batch_size if k is None else (k, batch_size)
        idx = rng.integers(0, len(self._feat), size=shape)
        return {"feat": self._feat[idx], "next_feat": self._next[idx]}

    def update(
        self,
        candidate_episodes: Sequence[np.ndarray],
        candidate_returns: Sequence[float],
        fraction: float = 0.3,
    ) -> int:
        """Sec. 3.6: replace up to int(fraction * N) of the worst demos with the best
        candidates, each only where the candidate's return is higher. Returns how many."""
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"Demonstrations.update: fraction={fraction}; must be in [0, 1]")
        if len(candidate_episodes) != len(candidate_returns):
            raise ValueError("Demonstrations.update: candidates and returns differ in length")
        for ep in candidate_episodes:
            shape = np.shape(ep)
            if len(shape) != 2 or shape[1] != self.feat_dim or shape[0] < 2:
                raise ValueError(f"candidate episode shape {shape}; need (T>=2, {self.feat_dim})")
        k = min(int(fraction * len(self)), len(candidate_episodes))
        worst = np.argsort(self.returns, kind="stable")[:k]
        best = np.argsort(-np.asarray(candidate_returns, np.float64), kind="stable")[:k]
        replaced = 0
        # Pair the i-th best candidate with the i-th worst demo; both orders are monotone, so
        # once a candidate fails to beat its demo no later pair can succeed.
        for d, c in zip(worst, best, strict=True):
            if candidate_returns[c] <= self.returns[d]:
                break
            self.episodes[d] = np.asarray(candidate_episodes[c], np.float32)
            self.returns[d] = float(candidate_returns[c])
            replaced += 1
        if replaced:
            self._build()
        return replaced
