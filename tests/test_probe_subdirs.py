"""Probes of the directories below a run's top level: ``checkpoints/``, ``buffers/P`` and
``policies/`` as links, or swapped for links while the run writes, are refused with a clear
error; nothing is written into, or pruned from, where the links point."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from cosil.runs.atomic import RunDirError
from cosil.runs.checkpoints import CheckpointManager
from cosil.runs.chunks import ChunkedArrayStore
from cosil.runs.policy_io import save_policy


def elsewhere(tmp_path: Path) -> Path:
    """A directory a link will point at, holding a decoy a prune would delete."""
    target = tmp_path / "elsewhere"
    target.mkdir()
    (target / "ckpt-000000.cosil").write_text("decoy")
    (target / "chunk-000000.cosil").write_text("decoy")
    return target


def swap_for_link(directory: Path, target: Path) -> None:
    directory.rename(directory.with_name(directory.name + ".moved"))
    directory.symlink_to(target)


def test_checkpoints_swapped_for_a_link_mid_run_are_not_written_or_pruned_there(tmp_path):
    target = elsewhere(tmp_path)
    manager = CheckpointManager(tmp_path / "run", keep=1)
    manager.save(1, {"x": np.zeros(3)})
    swap_for_link(tmp_path / "run" / "checkpoints", target)
    with pytest.raises(RunDirError, match="replaced"):
        manager.save(2, {"x": np.ones(3)})
    assert sorted(os.listdir(target)) == ["chunk-000000.cosil", "ckpt-000000.cosil"]


def test_a_buffer_directory_swapped_for_a_link_mid_run_gets_no_chunks(tmp_path) -> None:
    target = elsewhere(tmp_path)
    store = ChunkedArrayStore(tmp_path / "run" / "buffers" / "P")
    store.append({"obs": np.zeros((2, 3))})
    swap_for_link(tmp_path / "run" / "buffers" / "P", target)
    with pytest.raises(RunDirError, match="replaced"):
        store.append({"obs": np.ones((2, 3))})
    assert sorted(os.listdir(target)) == ["chunk-000000.cosil", "ckpt-000000.cosil"]
    assert (target / "chunk-000000.cosil").read_text() == "decoy"


@pytest.mark.parametrize("sub", ["buffers/P", "checkpoints"])
def test_a_directory_below_the_top_level_that_is_a_link_is_refused(tmp_path, sub) -> None:
    target = elsewhere(tmp_path)
    (tmp_path / "run" / "buffers").mkdir(parents=True)
    (tmp_path / "run" / sub).symlink_to(target)
    with pytest.raises(RunDirError, match="symbolic link"):
        if sub == "checkpoints":
            CheckpointManager(tmp_path / "run")
        else:
            ChunkedArrayStore(tmp_path / "run" / sub)
    assert (target / "chunk-000000.cosil").read_text() == "decoy"


def test_policies_as_a_link_get_no_policy_files(tmp_path) -> None:
    target = elsewhere(tmp_path)
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "policies").symlink_to(target)
    policy = {"params": {"w": np.zeros((2, 2), np.float32)}}
    with pytest.raises(RunDirError, match="symbolic link"):
        save_policy(tmp_path / "run", 0, policy, (8,), np.zeros(3), act_dim=2)
    assert sorted(os.listdir(target)) == ["chunk-000000.cosil", "ckpt-000000.cosil"]
