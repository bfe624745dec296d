"""Preallocated ring-buffer replay with O(1) insert and uniform O(batch) sampling.

Storage is plain numpy on the host (a 2 x 10^6-transition HalfCheetah buffer is ~0.6 GB and is
only paged in as it fills). Sampling gathers the rows with one fancy index per field; stacked
samples of shape (K, batch, ...) feed :func:`cosil.agents.sac.sac_update_many` directly.
For checkpointing, ``arrays``, ``ptr`` and ``size`` are public.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np


def as_generator(rng: np.random.Generator | int | object) -> np.random.Generator:
    """A numpy Generator from a Generator, an int seed or a JAX PRNG key."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, int | np.integer):
        return np.random.default_rng(int(rng))
    import jax

    data = np.asarray(
        jax.random.key_data(rng)
        if jax.dtypes.issubdtype(getattr(rng, "dtype", None), jax.dtypes.prng_key)
        else rng
    )
    return np.random.default_rng(data.astype(np.uint32).ravel().tolist())


class ReplayBuffer:
    """Fixed-capacity FIFO of transitions with named fields.

    Args:
        capacity: maximum number of transitions (Table 1: 2 x 10^6).
        shapes: per-field row shape, e.g. ``{"obs": (23,), "reward": ()}``.
        dtypes: optional per-field dtype (default float32).
    """

    def __init__(
        self,
        capacity: int,
        shapes: Mapping[str, Sequence[int]],
        dtypes: Mapping[str, np.dtype] | None = None,
    ) -> None:
        if capacity <= 0:
            raise ValueError(f"ReplayBuffer.capacity={capacity}; must be > 0")
        if not shapes:
            raise ValueError("ReplayBuffer.shapes is empty; give at least one field")
        dtypes = dict(dtypes or {})
        self.capacity = int(capacity)
        self.arrays: dict[str, np.ndarray] = {
            k: np.zeros((self.capacity, *tuple(s)), dtype=dtypes.get(k, np.float32))
            for k, s in shapes.items()
        }
        self.ptr = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(self.arrays)

    def _check(self, row: Mapping[str, object]) -> None:
        if set(row) != set(self.arrays):
            raise ValueError(f"fields {sorted(row)} != buffer fields {sorted(self.arrays)}")

    def add(self, **row: object) -> None:
        """Insert one transition (O(1))."""
        self._check(row)
        for k, v in row.items():
            self.arrays[k][self.ptr] = v
        self.ptr = (self.ptr + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def add_batch(self, rows: Mapping[str, np.ndarray]) -> None:
        """Insert n transitions at once (wraps around; keeps the newest when n > capacity)."""
        self._check(rows)
        rows = {k: np.asarray(v) for k, v in rows.items()}
        n = len(next(iter(rows.values())))
        for k, v in rows.items():  # all checked before any row is written
            want = (n, *self.arrays[k].shape[1:])
            if v.shape != want:
                raise ValueError(f"rows[{k!r}] has shape {v.shape}; expected {want}")
        if n == 0:
            return
        start = 0
        if n > self.capacity:
            start, n = n - self.capacity, self.capacity
        idx = (self.ptr + np.arange(n)) % self.capacity
        for k, v in rows.items():
            self.arrays[k][idx] = v[start:]
        self.ptr = int((self.ptr + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample_indices(self, rng: np.random.Generator, shape: int | tuple[int, ...]) -> np.ndarray:
        if self.size == 0:
            raise ValueError("cannot sample from an empty ReplayBuffer")
        return rng.integers(0, self.size, size=shape)

    def gather(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        return {k: a[idx] for k, a in self.arrays.items()}

    def sample(self, rng: np.random.Generator | int | object, batch_size: int) -> dict:
        """Uniform sample of ``batch_size`` transitions (with replacement)."""
        return self.gather(self.sample_indices(as_generator(rng), batch_size))

    def sample_stacked(
        self, rng: np.random.Generator | int | object, k: int, batch_size: int
    ) -> dict:
        """K independent uniform batches stacked as (K, batch_size, ...)."""
        return self.gather(self.sample_indices(as_generator(rng), (k, batch_size)))

    def state_dict(self) -> dict:
        return {"arrays": self.arrays, "ptr": self.ptr, "size": self.size}

    def load_state_dict(self, d: Mapping) -> None:
        for k, a in d["arrays"].items():
            self.arrays[k][...] = a
        self.ptr, self.size = int(d["ptr"]), int(d["size"])


def sample_mixed(
    buffers: Sequence[ReplayBuffer],
    fractions: Sequence[float],
    rng: np.random.Generator | int | object,
    batch_size: int,
    k: int | None = None,
) -> dict:
    """Batch drawn from several buffers in fixed proportions, e.g. Co-Adaptation's 90% current
    design / 10% all designs: ``sample_mixed([cur, all_], [0.9, 0.1], rng, 256)``."""
    if len(buffers) != len(fractions) or abs(sum(fractions) - 1.0) > 1e-6:
        raise ValueError(f"fractions={list(fractions)} must match the buffers and sum to 1")
    rng = as_generator(rng)
    counts = [int(round(f * batch_size)) for f in fractions]
    counts[0] += batch_size - sum(counts)
    lead = () if k is None else (k,)
    parts = [
        b.gather(b.sample_indices(rng, (*lead, c)))
        for b, c in zip(buffers, counts, strict=True)
        if c > 0
    ]
    axis = 0 if k is None else 1
    return {f: np.concatenate([p[f] for p in parts], axis=axis) for f in parts[0]}
