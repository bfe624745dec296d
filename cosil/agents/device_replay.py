"""Replay buffers that live on the accelerator: written and sampled inside compiled calls.

A :class:`DeviceBuffer` is a pytree (arrays plus a write pointer and a size, all device
values), so a compiled training step can take it, append the newest transition and sample its
batches with ``jax.random`` without a batch ever crossing the host boundary. The functions are
pure: each returns a new buffer (donate the old one to update it in place).

:class:`DeviceReplay` is the host-side handle the training loop holds: the current buffer and
host mirrors of its pointer and size, so that Python control flow (is a batch there yet?) never
waits for the device.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct


@struct.dataclass
class DeviceBuffer:
    """Rows of named columns in a ring of ``capacity`` rows (device arrays)."""

    arrays: dict[str, jax.Array]
    ptr: jax.Array  # int32: the next row written
    size: jax.Array  # int32: rows held (<= capacity)
    capacity: int = struct.field(pytree_node=False)


def empty_buffer(capacity: int, shapes: Mapping[str, Sequence[int]]) -> DeviceBuffer:
    """A buffer of ``capacity`` float32 rows with ``shapes`` per column."""
    if capacity <= 0 or not shapes:
        raise ValueError(f"capacity = {capacity}, shapes = {dict(shapes)}; need > 0 and a column")
    arrays = {k: jnp.zeros((capacity, *tuple(s)), jnp.float32) for k, s in shapes.items()}
    return DeviceBuffer(arrays, jnp.int32(0), jnp.int32(0), int(capacity))


def add_row(buf: DeviceBuffer, row: Mapping[str, jax.Array]) -> DeviceBuffer:
    """``buf`` with one more row at its pointer (pure; call inside jit)."""
    arrays = {
        k: jax.lax.dynamic_update_index_in_dim(a, jnp.asarray(row[k], a.dtype), buf.ptr, 0)
        for k, a in buf.arrays.items()
    }
    return buf.replace(
        arrays=arrays,
        ptr=(buf.ptr + 1) % buf.capacity,
        size=jnp.minimum(buf.size + 1, buf.capacity),
    )


@partial(jax.jit, donate_argnums=0)
def add_rows(buf: DeviceBuffer, rows: Mapping[str, jax.Array], n: jax.Array) -> DeviceBuffer:
    """``buf`` with the first ``n`` rows of ``rows`` appended (rows beyond ``n`` are ignored,
    so one compiled shape serves every count)."""
    m = next(iter(rows.values())).shape[0]
    i = jnp.arange(m)
    # Rows past n go to an out-of-range index and are dropped by the scatter.
    idx = jnp.where(i < n, (buf.ptr + i) % buf.capacity, buf.capacity)
    arrays = {k: a.at[idx].set(rows[k].astype(a.dtype), mode="drop") for k, a in buf.arrays.items()}
    n = jnp.minimum(n, buf.capacity)
    return buf.replace(
        arrays=arrays,
        ptr=(buf.ptr + n) % buf.capacity,
        size=jnp.minimum(buf.size + n, buf.capacity),
    )


def sample(buf: DeviceBuffer, key: jax.Array, shape: tuple[int, ...]) -> dict[str, jax.Array]:
    """Rows drawn uniformly (with replacement) from the ``size`` rows held; leading ``shape``."""
    idx = jax.random.randint(key, shape, 0, jnp.maximum(buf.size, 1))
    return {k: a[idx] for k, a in buf.arrays.items()}


def sample_mixed(
    bufs: Sequence[DeviceBuffer],
    counts: Sequence[int],
    key: jax.Array,
    k: int,
) -> dict[str, jax.Array]:
    """K batches with ``counts[i]`` rows from ``bufs[i]`` each, concatenated per batch."""
    keys = jax.random.split(key, len(bufs))
    parts = [sample(b, kk, (k, c)) for b, c, kk in zip(bufs, counts, keys, strict=True) if c > 0]
    return {f: jnp.concatenate([p[f] for p in parts], axis=1) for f in parts[0]}


def mixed_counts(batch_size: int, fractions: Sequence[float]) -> tuple[int, ...]:
    """Rows per buffer for a batch split by ``fractions`` (the first takes the rounding)."""
    counts = [int(round(f * batch_size)) for f in fractions]
    counts[0] += batch_size - sum(counts)
    return tuple(counts)


class DeviceReplay:
    """The training loop's handle on a :class:`DeviceBuffer`, with host mirrors of its pointer
    and size; ``len()`` never waits for the device."""

    def __init__(self, capacity: int, shapes: Mapping[str, Sequence[int]]) -> None:
        self.shapes = {k: tuple(s) for k, s in shapes.items()}
        self.buf = empty_buffer(capacity, self.shapes)
        self.ptr = 0
        self.size = 0

    @property
    def capacity(self) -> int:
        return self.buf.capacity

    @property
    def arrays(self) -> dict[str, jax.Array]:
        return self.buf.arrays

    def __len__(self) -> int:
        return self.size

    def advance(self, n: int) -> None:
        """Mirror ``n`` rows written on the device (by a compiled step)."""
        self.ptr = (self.ptr + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def add_rows(self, rows: Mapping[str, jax.Array], n: int) -> None:
        """Append the first ``n`` rows of ``rows`` (device or host arrays)."""
        self.buf = add_rows(self.buf, dict(rows), jnp.int32(n))
        self.advance(min(n, self.capacity))

    def clear(self) -> None:
        self.truncate(0)

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` rows (of a buffer that never wrapped)."""
        self.buf = self.buf.replace(ptr=jnp.int32(n), size=jnp.int32(n))
        self.ptr = self.size = int(n)

    def rows(self, start: int = 0, stop: int | None = None) -> dict[str, np.ndarray]:
        """Host copies of rows ``[start, stop)`` in storage order (for checkpoints)."""
        stop = self.size if stop is None else stop
        return {k: np.asarray(a[start:stop]) for k, a in self.buf.arrays.items()}

    def load(self, rows: Mapping[str, np.ndarray], ptr: int, size: int, at: np.ndarray) -> None:
        """Put host ``rows`` at storage indices ``at`` and set the pointer and size (restore)."""
        arrays = dict(self.buf.arrays)
        for k, a in rows.items():
            arrays[k] = arrays[k].at[jnp.asarray(at)].set(jnp.asarray(a, arrays[k].dtype))
        self.buf = self.buf.replace(arrays=arrays, ptr=jnp.int32(ptr), size=jnp.int32(size))
        self.ptr, self.size = int(ptr), int(size)
