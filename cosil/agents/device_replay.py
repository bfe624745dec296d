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

from cosil.agents.transfer import to_device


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
    layout = tuple((k, (int(capacity), *map(int, s))) for k, s in shapes.items())
    arrays, ptr, size = _zeros(layout)
    return DeviceBuffer(arrays, ptr, size, int(capacity))


@partial(jax.jit, static_argnums=0)
def _zeros(layout: tuple[tuple[str, tuple[int, ...]], ...]) -> tuple[dict, jax.Array, jax.Array]:
    # One compiled call for all columns (op by op, every column's shape would compile its own).
    return {k: jnp.zeros(shape, jnp.float32) for k, shape in layout}, jnp.int32(0), jnp.int32(0)


def pack_row(row: Mapping[str, object]) -> np.ndarray:
    """One row as a single float32 vector (columns in sorted order): one host-to-device copy
    per env step instead of one per column."""
    return np.concatenate([np.ravel(np.asarray(row[k], np.float32)) for k in sorted(row)])


def unpack_row(vec: jax.Array, like: DeviceBuffer) -> dict[str, jax.Array]:
    """The columns of a :func:`pack_row` vector, shaped as ``like``'s (call inside jit)."""
    out, i = {}, 0
    for k in sorted(like.arrays):
        shape = like.arrays[k].shape[1:]
        n = int(np.prod(shape, dtype=int))
        out[k] = vec[i : i + n].reshape(shape)
        i += n
    return out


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
    # Rows past n, and rows a longer batch would overwrite anyway, go to an out-of-range
    # index and are dropped by the scatter (keeping each index written once).
    keep = (i < n) & (i >= n - buf.capacity)
    idx = jnp.where(keep, (buf.ptr + i) % buf.capacity, buf.capacity)
    arrays = {k: a.at[idx].set(rows[k].astype(a.dtype), mode="drop") for k, a in buf.arrays.items()}
    return buf.replace(
        arrays=arrays,
        ptr=(buf.ptr + n) % buf.capacity,
        size=jnp.minimum(buf.size + n, buf.capacity),
    )


def sample(buf: DeviceBuffer, key: jax.Array, shape: tuple[int, ...]) -> dict[str, jax.Array]:
    """Rows drawn uniformly (with replacement) from the ``size`` rows held; leading ``shape``."""
    idx = jax.random.randint(key, shape, 0, jnp.maximum(buf.size, 1))
    return {k: a[idx] for k, a in buf.arrays.items()}


def sample_union(
    big: DeviceBuffer, stage: DeviceBuffer, key: jax.Array, shape: tuple[int, ...]
) -> dict[str, jax.Array]:
    """Rows drawn uniformly from ``big`` and ``stage`` together, as if one buffer (``big``
    holds the older rows, ``stage`` the newest; neither has wrapped)."""
    i = jax.random.randint(key, shape, 0, jnp.maximum(big.size + stage.size, 1))
    in_big = i < big.size
    i_big, i_stage = jnp.where(in_big, i, 0), jnp.where(in_big, 0, i - big.size)
    out = {}
    for k, a in big.arrays.items():
        mask = in_big.reshape(in_big.shape + (1,) * (a.ndim - 1))
        out[k] = jnp.where(mask, a[i_big], stage.arrays[k][i_stage])
    return out


def sample_own_and_all(
    C: DeviceBuffer,
    stage: DeviceBuffer,
    P: DeviceBuffer,
    counts: tuple[int, int],
    key: jax.Array,
    k: int,
) -> dict[str, jax.Array]:
    """K batches of ``counts[0]`` rows from C (with its staged rows) and ``counts[1]`` from
    P, concatenated per batch (the Co-Adaptation code's 90/10 mix)."""
    k_c, k_p = jax.random.split(key)
    own = sample_union(C, stage, k_c, (k, counts[0]))
    rest = sample(P, k_p, (k, counts[1]))
    return {f: jnp.concatenate([own[f], rest[f]], axis=1) for f in own}


def mixed_counts(batch_size: int, fractions: Sequence[float]) -> tuple[int, ...]:
    """Rows per buffer for a batch split by ``fractions`` (the first takes the rounding)."""
    counts = [int(round(f * batch_size)) for f in fractions]
    counts[0] += batch_size - sum(counts)
    return tuple(counts)


class DeviceReplay:
    """The training loop's handle on a buffer on the device, with host mirrors of its size.

    With ``stage_rows`` the newest rows go to a small staging buffer (written every env step
    inside the compiled step) that ``flush`` appends to the main ring once per episode: a
    computation that both reads a large buffer and updates it in place makes XLA copy it
    (megabytes a step); one that only reads it does not. Samples cover both, as one buffer.
    """

    def __init__(
        self, capacity: int, shapes: Mapping[str, Sequence[int]], stage_rows: int = 0
    ) -> None:
        self.shapes = {k: tuple(s) for k, s in shapes.items()}
        self.buf = empty_buffer(capacity, self.shapes)
        self.stage = empty_buffer(stage_rows, self.shapes) if stage_rows else None
        self.ptr = 0
        self.size = 0
        self.staged = 0

    @property
    def capacity(self) -> int:
        return self.buf.capacity

    @property
    def arrays(self) -> dict[str, jax.Array]:
        """The main ring's columns (call ``flush`` first for the newest rows)."""
        return self.buf.arrays

    def __len__(self) -> int:
        return self.size + self.staged

    def advance(self, n: int) -> None:
        """Mirror ``n`` rows written on the device into the main ring."""
        self.ptr = (self.ptr + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def staged_one(self) -> None:
        """Mirror one row written into the staging buffer (by a compiled step)."""
        self.staged += 1

    def flush(self) -> None:
        """Append the staged rows to the main ring (one compiled call)."""
        if self.stage is None or not self.staged:
            return
        self.add_rows(self.stage.arrays, self.staged)
        self.stage = self.stage.replace(ptr=to_device(np.int32(0)), size=to_device(np.int32(0)))
        self.staged = 0

    def add_rows(self, rows: Mapping[str, jax.Array], n: int) -> None:
        """Append the first ``n`` rows of ``rows`` (device or host arrays) to the main ring."""
        self.buf = add_rows(self.buf, dict(rows), to_device(np.int32(n)))
        self.advance(n)

    def clear(self) -> None:
        self.truncate(0)

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` rows of the main ring (which never wrapped); drop staged rows."""
        self.buf = self.buf.replace(ptr=to_device(np.int32(n)), size=to_device(np.int32(n)))
        self.ptr = self.size = int(n)
        if self.stage is not None:
            self.stage = self.stage.replace(ptr=to_device(np.int32(0)), size=to_device(np.int32(0)))
        self.staged = 0

    def rows(self, start: int = 0, stop: int | None = None) -> dict[str, np.ndarray]:
        """Host copies of the main ring's rows ``[start, stop)`` in storage order."""
        stop = self.size if stop is None else stop
        return {k: np.asarray(a[start:stop]) for k, a in self.buf.arrays.items()}

    def load(self, rows: Mapping[str, np.ndarray], ptr: int, size: int, at: np.ndarray) -> None:
        """Put host ``rows`` at storage indices ``at`` and set the pointer and size (restore)."""
        host = {k: np.asarray(a, self.buf.arrays[k].dtype) for k, a in rows.items()}
        arrays = _put_rows(dict(self.buf.arrays), np.asarray(at, np.int32), host)
        self.buf = self.buf.replace(
            arrays=arrays, ptr=to_device(np.int32(ptr)), size=to_device(np.int32(size))
        )
        self.ptr, self.size = int(ptr), int(size)


@partial(jax.jit, donate_argnums=0)
def _put_rows(
    arrays: dict[str, jax.Array], at: jax.Array, rows: dict[str, jax.Array]
) -> dict[str, jax.Array]:
    """``arrays`` with ``rows`` written at storage indices ``at`` (a restore: one call)."""
    return {k: a.at[at].set(rows[k]) if k in rows else a for k, a in arrays.items()}
