"""Replay on the device: ring writes inside compiled calls, sampling only from rows held."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil.agents.device_replay import (
    DeviceReplay,
    add_row,
    add_rows,
    empty_buffer,
    mixed_counts,
    sample,
    sample_own_and_all,
)

SHAPES = {"obs": (3,), "reward": ()}


def rows(start: int, n: int) -> dict[str, np.ndarray]:
    i = np.arange(start, start + n, dtype=np.float32)
    return {"obs": np.stack([i, i + 0.5, -i], 1), "reward": i}


def test_add_row_is_a_ring_inside_jit() -> None:
    buf = empty_buffer(4, SHAPES)
    step = jax.jit(add_row)
    for i in range(6):
        buf = step(buf, {k: v[0] for k, v in rows(i, 1).items()})
    assert int(buf.ptr) == 2 and int(buf.size) == 4
    np.testing.assert_array_equal(np.asarray(buf.arrays["reward"]), [4, 5, 2, 3])


def test_add_rows_ignores_rows_past_n_and_wraps() -> None:
    add_rows.clear_cache()  # what tests run before this one compiled (another order, xdist)
    buf = empty_buffer(5, SHAPES)
    buf = add_rows(buf, rows(0, 4), jnp.int32(3))  # the 4th row is padding
    buf = add_rows(buf, rows(10, 4), jnp.int32(4))  # wraps: 3, 4, then 0, 1
    np.testing.assert_array_equal(np.asarray(buf.arrays["reward"]), [12, 13, 2, 10, 11])
    assert (int(buf.ptr), int(buf.size)) == (2, 5)
    assert add_rows._cache_size() == 1  # one compiled shape for every count


def test_samples_come_only_from_the_rows_held() -> None:
    replay = DeviceReplay(100, SHAPES)
    replay.add_rows(rows(0, 7), 7)
    batch = jax.jit(sample, static_argnums=2)(replay.buf, jax.random.PRNGKey(0), (50, 8))
    values = np.asarray(batch["reward"])
    assert values.shape == (50, 8) and set(np.unique(values)) == set(range(7))
    np.testing.assert_array_equal(np.asarray(batch["obs"])[..., 0], values)  # rows stay whole


def test_mixed_batches_take_their_counts_from_each_buffer() -> None:
    a, b = DeviceReplay(10, SHAPES), DeviceReplay(10, SHAPES)
    a.add_rows(rows(0, 5), 5)
    b.add_rows(rows(100, 5), 5)
    counts = mixed_counts(256, [0.9, 0.1])
    assert counts == (230, 26)
    stage = empty_buffer(4, SHAPES)  # C's staged rows: none yet
    batch = sample_own_and_all(a.buf, stage, b.buf, counts, jax.random.PRNGKey(1), 3)
    r = np.asarray(batch["reward"])
    assert r.shape == (3, 256)
    assert (r[:, :230] < 100).all() and (r[:, 230:] >= 100).all()


def test_rows_and_load_round_trip_for_checkpoints() -> None:
    replay = DeviceReplay(6, SHAPES)
    replay.add_rows(rows(0, 8), 8)  # wrapped: storage holds rows 6, 7, 2, 3, 4, 5
    saved = replay.rows()
    other = DeviceReplay(6, SHAPES)
    other.load(saved, replay.ptr, replay.size, np.arange(6))
    for k in SHAPES:
        np.testing.assert_array_equal(np.asarray(other.arrays[k]), np.asarray(replay.arrays[k]))
    assert (other.ptr, other.size, int(other.buf.ptr)) == (2, 6, 2)
    with pytest.raises(ValueError, match="capacity"):
        DeviceReplay(0, SHAPES)


def test_a_packed_row_unpacks_to_its_columns_inside_jit() -> None:
    from cosil.agents.device_replay import pack_row, unpack_row

    buf = empty_buffer(3, {"obs": (2, 2), "reward": (), "z": (3,)})
    row = {"z": [7.0, 8.0, 9.0], "obs": [[1.0, 2.0], [3.0, 4.0]], "reward": 5.0}
    vec = pack_row(row)
    assert vec.shape == (8,) and vec.dtype == np.float32
    back = jax.jit(unpack_row)(vec, buf)
    for k, v in row.items():
        np.testing.assert_array_equal(np.asarray(back[k]), np.asarray(v, np.float32))


def test_union_samples_cover_the_ring_and_the_staged_rows_as_one_buffer() -> None:
    from cosil.agents.device_replay import sample_union

    replay = DeviceReplay(10, SHAPES, stage_rows=4)
    replay.add_rows(rows(0, 5), 5)
    for r in range(100, 103):
        replay.stage = jax.jit(add_row)(replay.stage, {k: v[0] for k, v in rows(r, 1).items()})
        replay.staged_one()
    assert len(replay) == 8
    batch = sample_union(replay.buf, replay.stage, jax.random.PRNGKey(2), (4000,))
    values, counts = np.unique(np.asarray(batch["reward"]), return_counts=True)
    assert set(values) == {0, 1, 2, 3, 4, 100, 101, 102}
    assert counts.min() > 4000 / 8 * 0.8  # uniform over the 8 rows held
    replay.flush()
    assert (len(replay), replay.staged, replay.size) == (8, 0, 8)
    np.testing.assert_array_equal(np.asarray(replay.arrays["reward"])[5:8], [100, 101, 102])
