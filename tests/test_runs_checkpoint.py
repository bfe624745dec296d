"""Checkpoint container, atomic writes and the rotating CheckpointManager."""

from __future__ import annotations

import errno
import os
import re
from collections import namedtuple
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from cosil.runs import atomic, checkpoint
from cosil.runs.atomic import RunDirError, atomic_write_json, atomic_write_text
from cosil.runs.checkpoint import (
    CheckpointError,
    generator_from_state,
    load_tree,
    read_meta,
    save_tree,
    verify,
)
from cosil.runs.checkpoints import CheckpointManager

AdamLike = optax.ScaleByAdamState  # a namedtuple the decoder allows


def _state() -> dict:
    rng = np.random.default_rng(7)
    gen = np.random.default_rng(123)
    gen.standard_normal(5)  # advance so the state is not the seed's
    mt = np.random.Generator(np.random.MT19937(5))
    return {
        "params": {
            "w": rng.standard_normal((3, 4)).astype(np.float32),
            "b64": rng.standard_normal(4),
            "jax_w": jnp.arange(6, dtype=jnp.float32).reshape(2, 3) / 7,
        },
        "opt": AdamLike(np.int32(3), (np.zeros(2, np.float32), [np.ones(1)]), None),
        "key_legacy": jax.random.PRNGKey(42),
        "key_typed": jax.random.key(3),
        "gen": gen.bit_generator.state,
        "mt": mt.bit_generator.state,
        "ints": np.arange(5, dtype=np.int64),
        "u32": np.array([0, 2**32 - 1], np.uint32),
        "mask": np.array([True, False, True]),
        "empty": np.zeros((0, 3), np.float32),
        "scalar0d": np.array(2.5, np.float16),
        "npscalar": np.float64(1.0 / 3.0),
        "tup": (1, 2.5, "x"),
        "lst": [1, (2, [3])],
        "none": None,
        "flags": [True, False],
        "big": 2**100 + 1,
        "floats": [float("inf"), -0.0, 1e-310, 0.1],
        "blob": b"\x00\xffabc",
        7: "int key",
        "z_first": 1,
        "a_second": 2,
    }


def _assert_same(a, b, where="tree"):
    assert type(a) is type(b) or (hasattr(a, "dtype") and hasattr(b, "dtype")), (
        f"{where}: {type(a)} vs {type(b)}"
    )
    if isinstance(a, dict):
        assert list(a) == list(b), f"{where}: key order"
        for k in a:
            _assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, tuple | list):
        assert len(a) == len(b)
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{where}[{i}]")
    elif hasattr(a, "dtype") and jax.dtypes.issubdtype(a.dtype, jax.dtypes.prng_key):
        assert jax.random.key_impl(a) == jax.random.key_impl(b)
        np.testing.assert_array_equal(jax.random.key_data(a), jax.random.key_data(b))
    elif hasattr(a, "dtype"):
        a_np, b_np = np.asarray(a), np.asarray(b)
        assert a_np.dtype == b_np.dtype and a_np.shape == b_np.shape, where
        assert a_np.tobytes() == b_np.tobytes(), f"{where}: bytes differ"
    elif isinstance(a, float):
        assert a.hex() == b.hex(), where
    else:
        assert a == b, where


def test_round_trip_is_bit_exact_and_keeps_types(tmp_path: Path) -> None:
    tree = _state()
    p = tmp_path / "s.cosil"
    digest = save_tree(p, tree, meta={"step": 5})
    assert verify(p) == digest
    back, meta = load_tree(p, with_meta=True)
    assert meta == {"step": 5}
    _assert_same(tree, back)
    assert isinstance(back["opt"], AdamLike)
    assert isinstance(back["params"]["jax_w"], jax.Array)
    assert isinstance(back["npscalar"], np.float64)
    assert isinstance(back["tup"], tuple) and isinstance(back["lst"], list)
    # Restored RNGs continue the same stream as the originals.
    g1 = np.random.default_rng(123)
    g1.standard_normal(5)
    g2 = generator_from_state(back["gen"])
    np.testing.assert_array_equal(g1.random(4), g2.random(4))
    np.testing.assert_array_equal(
        jax.random.normal(tree["key_typed"], (3,)), jax.random.normal(back["key_typed"], (3,))
    )
    # Loaded arrays are writable (buffers are updated in place after resume).
    back["ints"][0] = 99
    assert read_meta(p) == {"step": 5}


def test_arrays_are_64_byte_aligned_in_file(tmp_path: Path) -> None:
    p = tmp_path / "a.cosil"
    save_tree(p, {"a": np.ones(3, np.int8), "b": np.ones(5, np.float64)})
    import json
    import struct

    raw = p.read_bytes()
    (hlen,) = struct.unpack("<Q", raw[8:16])
    header = json.loads(raw[16 : 16 + hlen])
    assert [e["offset"] % 64 for e in header["arrays"]] == [0, 0]


@pytest.mark.parametrize("where", ["header", "payload", "digest", "truncate"])
def test_damaged_file_fails_verification(tmp_path: Path, where: str) -> None:
    p = tmp_path / "s.cosil"
    save_tree(p, {"x": np.arange(1000, dtype=np.float32), "n": 12345})
    raw = bytearray(p.read_bytes())
    if where == "truncate":
        raw = raw[:-100]
    else:
        pos = {"header": 40, "payload": len(raw) - 500, "digest": len(raw) - 3}[where]
        raw[pos] ^= 0x01
    p.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError):
        verify(p)
    with pytest.raises(CheckpointError):
        load_tree(p)


def test_unsupported_values_name_their_path(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match=r"tree\['a'\]\[1\]"):
        save_tree(tmp_path / "x.cosil", {"a": [1, object()]})
    with pytest.raises(TypeError, match="object"):
        save_tree(tmp_path / "x.cosil", {"a": np.array([None])})
    # Kinds a checkpoint could not load back are refused when saving, naming the path.
    for bad in (np.array(["text"]), np.array(["2026-01-01"], "datetime64[D]"), np.zeros(2, "V4")):
        message = rf"tree\['b'\].*{re.escape(str(bad.dtype))}.*plain numeric"
        with pytest.raises(TypeError, match=message):
            save_tree(tmp_path / "x.cosil", {"b": bad})
    assert list(tmp_path.iterdir()) == []


def test_generator_from_state_rejects_unknown() -> None:
    with pytest.raises(ValueError, match="bit_generator"):
        generator_from_state({"bit_generator": "Evil"})


# -- atomic writes -----------------------------------------------------------------------------


def _fail_with(err: int):
    def boom(*a, **k):
        raise OSError(err, os.strerror(err))

    return boom


@pytest.mark.parametrize(
    "err,words",
    [(errno.ENOSPC, "disk full"), (errno.EACCES, "permission denied"), (errno.EROFS, "read-only")],
)
def test_failed_replace_keeps_old_file_and_no_temp(tmp_path: Path, monkeypatch, err, words):
    p = tmp_path / "f.json"
    atomic_write_json(p, {"v": 1})
    monkeypatch.setattr(atomic.os, "replace", _fail_with(err))
    with pytest.raises(RunDirError, match=words) as info:
        atomic_write_json(p, {"v": 2})
    assert str(p) in str(info.value)
    assert [x.name for x in tmp_path.iterdir()] == ["f.json"]
    assert p.read_text().strip().replace(" ", "").replace("\n", "") == '{"v":1}'


def test_failed_fsync_midway_leaves_nothing(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(atomic.os, "fsync", _fail_with(errno.ENOSPC))
    with pytest.raises(RunDirError, match="disk full"):
        atomic_write_text(tmp_path / "t.txt", "hello")
    assert list(tmp_path.iterdir()) == []


def test_unwritable_directory_message(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(atomic.tempfile, "mkstemp", _fail_with(errno.EACCES))
    with pytest.raises(RunDirError, match="permission denied") as info:
        atomic_write_text(tmp_path / "t.txt", "hello")
    assert str(tmp_path) in str(info.value)


def test_nan_in_json_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="JSON"):
        atomic_write_json(tmp_path / "x.json", {"a": float("nan")})


# -- manager -----------------------------------------------------------------------------------


def test_manager_keeps_last_two(tmp_path: Path) -> None:
    m = CheckpointManager(tmp_path, keep=2)
    assert m.load_latest() is None
    for step in (1, 2, 3, 10):
        m.save(step, {"step": step, "w": np.full(4, step, np.float32)})
    assert [s for s, _ in m.list_checkpoints()] == [10, 3]
    step, tree = m.load_latest()
    assert step == 10 and tree["w"][0] == 10
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "ckpt-000003.cosil",
        "ckpt-000010.cosil",
    ]


def test_corrupt_newest_falls_back_with_warning(tmp_path: Path) -> None:
    m = CheckpointManager(tmp_path)
    m.save(1, {"v": np.arange(100)})
    newest = m.save(2, {"v": np.arange(100) * 2})
    raw = bytearray(newest.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    newest.write_bytes(bytes(raw))
    with pytest.warns(RuntimeWarning, match="ckpt-000002"):
        step, tree = m.load_latest()
    assert step == 1 and tree["v"][5] == 5
    with pytest.warns(RuntimeWarning):
        assert [s for s, _ in m.list_valid()] == [1]
    # Resuming from 1 and saving 2 again replaces the corrupt one; older timeline pruned right.
    m.save(2, {"v": np.arange(3)})
    assert [s for s, _ in m.list_valid()] == [2, 1]


def test_all_corrupt_returns_none(tmp_path: Path) -> None:
    m = CheckpointManager(tmp_path)
    m.save(1, {"v": 1})
    m.path_for(1).write_bytes(b"COSILCK1garbage")
    with pytest.warns(RuntimeWarning):
        assert m.load_latest() is None


def test_saving_an_earlier_step_drops_abandoned_future(tmp_path: Path) -> None:
    m = CheckpointManager(tmp_path, keep=3)
    for s in (1, 2, 3):
        m.save(s, {"s": s})
    m.save(2, {"s": "again"})  # resumed from 2 (3 was bad): 3 is from an abandoned timeline
    assert [s for s, _ in m.list_checkpoints()] == [2, 1]
    assert m.load_latest()[1] == {"s": "again"}


def test_failed_checkpoint_write_is_never_trusted(tmp_path: Path, monkeypatch) -> None:
    m = CheckpointManager(tmp_path, keep=1)
    m.save(1, {"v": np.arange(10)})
    monkeypatch.setattr(atomic.os, "replace", _fail_with(errno.ENOSPC))
    with pytest.raises(RunDirError, match="disk full") as info:
        m.save(2, {"v": np.arange(10) + 1})
    assert "ckpt-000002.cosil" in str(info.value)
    monkeypatch.undo()
    # The old checkpoint survives (no pruning after a failed write) and nothing else exists.
    assert [p.name for p in m.directory.iterdir()] == ["ckpt-000001.cosil"]
    assert m.load_latest()[0] == 1


def test_writer_crash_midway_leaves_no_file(tmp_path: Path, monkeypatch) -> None:
    m = CheckpointManager(tmp_path)
    m.save(1, {"v": 1})
    calls = {"n": 0}
    real = checkpoint._HashingWriter.write

    def flaky(self, data):
        calls["n"] += 1
        if calls["n"] == 4:  # inside the payload, after the header went out
            raise OSError(errno.ENOSPC, "No space left on device")
        real(self, data)

    monkeypatch.setattr(checkpoint._HashingWriter, "write", flaky)
    with pytest.raises(RunDirError, match="disk full"):
        m.save(2, {"a": np.zeros(1000), "b": np.ones(1000)})
    monkeypatch.undo()
    assert [p.name for p in m.directory.iterdir()] == ["ckpt-000001.cosil"]


def test_stale_temp_file_is_ignored_left_to_readers_and_cleaned_by_the_writer(tmp_path) -> None:
    d = tmp_path / "checkpoints"
    d.mkdir()
    (d / ".ckpt-000005.cosil.abc.tmp").write_bytes(b"half")
    assert CheckpointManager(tmp_path, read_only=True).load_latest() is None
    m = CheckpointManager(tmp_path)
    assert m.load_latest() is None
    assert [p.name for p in d.iterdir()] == [
        ".ckpt-000005.cosil.abc.tmp"
    ]  # reading changes nothing
    m.save(1, {"a": np.zeros(3)})
    assert [p.name for p in d.iterdir()] == ["ckpt-000001.cosil"]


def test_a_read_only_manager_creates_nothing_and_writes_nothing(tmp_path: Path) -> None:
    m = CheckpointManager(tmp_path / "run", read_only=True)
    assert m.list_checkpoints() == [] and m.load_latest() is None
    assert not (tmp_path / "run").exists()
    CheckpointManager(tmp_path).save(3, {"a": np.ones(2)})
    reader = CheckpointManager(tmp_path, read_only=True)
    assert reader.load_latest()[0] == 3
    with pytest.raises(ValueError, match="read-only"):
        reader.save(4, {"a": np.ones(2)})
    assert [s for s, _ in reader.list_checkpoints()] == [3]


def test_manager_validates_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="keep"):
        CheckpointManager(tmp_path, keep=0)
    with pytest.raises(ValueError, match="step"):
        CheckpointManager(tmp_path).save(-1, {})


def test_optax_state_round_trip_continues_training(tmp_path: Path) -> None:
    import optax

    params = {"w": jnp.ones((3, 2)), "b": jnp.zeros(2)}
    opt = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(1e-2))
    state = opt.init(params)
    grads = jax.tree.map(lambda x: x * 0.5, params)
    _, state = opt.update(grads, state, params)
    save_tree(tmp_path / "o.cosil", {"params": params, "opt": state})
    back = load_tree(tmp_path / "o.cosil")
    assert jax.tree.structure(back["opt"]) == jax.tree.structure(state)
    u1, _ = opt.update(grads, state, params)
    u2, _ = opt.update(grads, back["opt"], back["params"])
    for a, b in zip(jax.tree.leaves(u1), jax.tree.leaves(u2), strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_namedtuple_outside_the_allow_list_is_refused(tmp_path: Path) -> None:
    Local = namedtuple("Local", ["a", "b"])
    save_tree(tmp_path / "n.cosil", {"s": Local(1, np.arange(2))})
    with pytest.raises(CheckpointError, match=r"n\.cosil.*Local.*not one cosil restores"):
        load_tree(tmp_path / "n.cosil")
