"""Append-only chunk store for the all-designs buffer P."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np
import pytest

from cosil.runs import atomic
from cosil.runs.atomic import RunDirError
from cosil.runs.checkpoint import CheckpointError
from cosil.runs.checkpoints import CheckpointManager
from cosil.runs.chunks import ChunkedArrayStore


def _buffer(capacity: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "obs": rng.standard_normal((capacity, 23)).astype(np.float32),
        "action": rng.standard_normal((capacity, 6)).astype(np.float32),
        "done": rng.random(capacity) < 0.01,
    }


def _chunk_files(d: Path) -> list[Path]:
    return sorted(d.glob("chunk-*.cosil"))


def test_sync_writes_only_new_rows(tmp_path: Path) -> None:
    buf = _buffer(5000)
    store = ChunkedArrayStore(tmp_path / "P")
    store.sync(buf, 3000)
    first = _chunk_files(tmp_path / "P")
    assert len(first) == 1
    size_3000 = first[0].stat().st_size
    m = store.sync(buf, 3100)
    files = _chunk_files(tmp_path / "P")
    assert len(files) == 2 and files[0].stat().st_size == size_3000  # old chunk untouched
    # The new chunk holds ~100 rows: roughly 100/3000 of the first (plus a small header).
    assert files[1].stat().st_size < size_3000 * 100 / 3000 + 4096
    assert m["n_rows"] == 3100 and [c["rows"] for c in m["chunks"]] == [3000, 100]
    assert store.sync(buf, 3100) == m  # nothing new: no file
    assert len(_chunk_files(tmp_path / "P")) == 2


def test_load_returns_exact_prefix_and_ranges(tmp_path: Path) -> None:
    buf = _buffer(1000, seed=1)
    store = ChunkedArrayStore(tmp_path)
    for n in (100, 250, 600, 1000):
        store.sync(buf, n)
    for n in (0, 1, 100, 101, 599, 1000):
        got = store.load(n)
        for k in buf:
            assert got[k].dtype == buf[k].dtype
            np.testing.assert_array_equal(got[k], buf[k][:n])
    part = store.load(700, start=240)
    np.testing.assert_array_equal(part["obs"], buf["obs"][240:700])
    out = {k: np.zeros_like(v) for k, v in buf.items()}
    view = store.load(out=out)
    np.testing.assert_array_equal(out["action"], buf["action"])
    assert view["obs"].base is out["obs"] or view["obs"] is out["obs"]
    with pytest.raises(ValueError, match="rows"):
        store.load(1001)


def test_chunks_beyond_checkpoint_are_ignored(tmp_path: Path) -> None:
    buf = _buffer(2000, seed=2)
    store = ChunkedArrayStore(tmp_path / "P")
    ckpts = CheckpointManager(tmp_path)
    ckpts.save(1, {"P": store.sync(buf, 800)})
    store.sync(buf, 1500)  # chunk 1 lands, then the process dies before checkpoint 2
    _, tree = ckpts.load_latest()
    resumed = ChunkedArrayStore(tmp_path / "P", manifest=tree["P"])
    assert resumed.n_rows == 800
    assert [p.name for p in resumed.unreferenced_files()] == ["chunk-000001.cosil"]
    np.testing.assert_array_equal(resumed.load()["obs"], buf["obs"][:800])
    # The resumed timeline produces different rows; its chunk 1 replaces the stale one.
    other = _buffer(2000, seed=3)
    resumed.sync({k: np.concatenate([buf[k][:800], other[k][800:]]) for k in buf}, 1000)
    np.testing.assert_array_equal(resumed.load()["obs"][800:], other["obs"][800:1000])
    assert resumed.unreferenced_files() == []


def test_corrupt_or_swapped_chunk_is_detected(tmp_path: Path) -> None:
    buf = _buffer(300, seed=4)
    store = ChunkedArrayStore(tmp_path)
    store.sync(buf, 100)
    manifest = store.sync(buf, 300)
    path = tmp_path / manifest["chunks"][1]["file"]
    raw = bytearray(path.read_bytes())
    raw[-200] ^= 0x10
    path.write_bytes(bytes(raw))
    reopened = ChunkedArrayStore(tmp_path, manifest=manifest)
    np.testing.assert_array_equal(reopened.load(100)["obs"], buf["obs"][:100])  # chunk 0 fine
    with pytest.raises(CheckpointError, match="SHA-256"):
        reopened.load(300)
    with pytest.raises(CheckpointError):
        reopened.verify()
    # An intact chunk that is not the one the manifest names (another timeline) is refused.
    other = ChunkedArrayStore(tmp_path / "other")
    other.sync(_buffer(300, seed=5), 100)
    other.sync(_buffer(300, seed=5), 300)
    os.replace(tmp_path / "other" / "chunk-000001.cosil", path)
    with pytest.raises(CheckpointError, match="manifest"):
        reopened.load(300)
    path.unlink()
    with pytest.raises(CheckpointError, match="missing"):
        reopened.load(300)


def test_ring_buffer_wraparound(tmp_path: Path) -> None:
    cap = 100
    stream = _buffer(350, seed=6)
    ring = {k: np.zeros_like(v[:cap]) for k, v in stream.items()}
    store = ChunkedArrayStore(tmp_path)
    for total in range(0, 351, 70):
        for i in range(max(0, total - 70), total):
            for k in ring:
                ring[k][i % cap] = stream[k][i]
        store.sync(ring, total)
    got = store.load()
    for k in stream:
        np.testing.assert_array_equal(got[k], stream[k][:350])
    with pytest.raises(ValueError, match="overwritten"):
        store.sync(ring, 350 + cap + 1)


def test_schema_and_append_only_are_enforced(tmp_path: Path) -> None:
    store = ChunkedArrayStore(tmp_path)
    store.append({"a": np.zeros((3, 2), np.float32)})
    with pytest.raises(ValueError, match="dtype"):
        store.append({"a": np.zeros((3, 2), np.float64)})
    with pytest.raises(ValueError, match="columns"):
        store.append({"b": np.zeros((3, 2), np.float32)})
    with pytest.raises(ValueError, match="same number of rows"):
        ChunkedArrayStore(tmp_path / "x").append({"a": np.zeros(3), "b": np.zeros(4)})
    with pytest.raises(ValueError, match="append-only"):
        store.sync({"a": np.zeros((5, 2), np.float32)}, 2)


def test_failed_chunk_write_leaves_store_unchanged(tmp_path: Path, monkeypatch) -> None:
    buf = _buffer(200)
    store = ChunkedArrayStore(tmp_path)
    store.sync(buf, 100)
    before = store.manifest()

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", full)
    with pytest.raises(RunDirError, match="disk full"):
        store.sync(buf, 200)
    monkeypatch.undo()
    assert store.manifest() == before and len(_chunk_files(tmp_path)) == 1
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert store.sync(buf, 200)["n_rows"] == 200  # retry after space is freed works
