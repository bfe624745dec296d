"""Replay buffer: ring insert, uniform sampling over filled rows, mixing, capacity."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from cosil.agents.replay import ReplayBuffer, sample_mixed


def small(cap: int = 5) -> ReplayBuffer:
    return ReplayBuffer(cap, {"obs": (2,), "reward": ()})


def test_add_wraps_fifo():
    buf = small()
    for i in range(7):
        buf.add(obs=[i, -i], reward=float(i))
    assert len(buf) == 5 and buf.ptr == 2
    assert sorted(buf.arrays["reward"].tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]
    np.testing.assert_array_equal(buf.arrays["obs"][0], [5, -5])


def test_add_batch_wraps_and_keeps_newest():
    buf = small()
    buf.add_batch({"obs": np.zeros((3, 2)), "reward": np.arange(3.0)})
    buf.add_batch({"obs": np.zeros((4, 2)), "reward": np.arange(3.0, 7.0)})
    assert len(buf) == 5 and buf.ptr == 2
    assert sorted(buf.arrays["reward"].tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]
    buf.add_batch({"obs": np.zeros((12, 2)), "reward": np.arange(12.0)})
    assert sorted(buf.arrays["reward"].tolist()) == [7.0, 8.0, 9.0, 10.0, 11.0]


def test_sample_only_filled_rows_uniformly_and_seeded():
    buf = ReplayBuffer(1000, {"obs": (1,), "reward": ()})
    buf.add_batch({"obs": np.arange(10.0)[:, None], "reward": np.arange(10.0)})
    s = buf.sample(np.random.default_rng(0), 20_000)
    assert s["obs"].shape == (20_000, 1) and s["reward"].max() <= 9
    counts = np.bincount(s["reward"].astype(int), minlength=10)
    assert counts.min() > 1800 and counts.max() < 2200
    np.testing.assert_array_equal(s["obs"][:, 0], s["reward"])  # rows stay aligned
    a = buf.sample_stacked(jax.random.PRNGKey(3), 4, 8)["reward"]
    b = buf.sample_stacked(jax.random.PRNGKey(3), 4, 8)["reward"]
    assert a.shape == (4, 8)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(buf.sample(5, 8)["reward"], buf.sample(5, 8)["reward"])


def test_mixed_sampling_proportions():
    cur, allb = small(100), small(100)
    cur.add_batch({"obs": np.zeros((50, 2)), "reward": np.ones(50)})
    allb.add_batch({"obs": np.zeros((50, 2)), "reward": np.zeros(50)})
    s = sample_mixed([cur, allb], [0.9, 0.1], np.random.default_rng(0), 256)
    assert s["reward"].shape == (256,) and s["reward"].sum() == 230
    s = sample_mixed([cur, allb], [0.9, 0.1], np.random.default_rng(0), 256, k=3)
    assert s["reward"].shape == (3, 256) and np.all(s["reward"].sum(1) == 230)


def test_errors_and_paper_capacity():
    with pytest.raises(ValueError, match="empty"):
        small().sample(0, 4)
    with pytest.raises(ValueError, match="fields"):
        small().add(obs=[0, 0])
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(0, {"r": ()})
    # Table 1: 2 x 10^6 transitions with HalfCheetah + design shapes (pages are lazily mapped)
    big = ReplayBuffer(
        2_000_000,
        {
            "obs": (23,),
            "action": (6,),
            "reward": (),
            "next_obs": (23,),
            "done": (),
            "feat": (8,),
            "next_feat": (8,),
        },
    )
    big.add_batch({k: np.ones((300, *a.shape[1:]), np.float32) for k, a in big.arrays.items()})
    st = big.state_dict()
    assert st["ptr"] == 300 and st["arrays"]["obs"].shape == (2_000_000, 23)


def test_add_batch_names_a_column_of_the_wrong_shape_and_adds_nothing():
    buf = ReplayBuffer(10, {"obs": (2,), "reward": ()})
    with pytest.raises(ValueError, match=r"rows\['obs'\] has shape \(3, 5\); expected \(3, 2\)"):
        buf.add_batch({"obs": np.zeros((3, 5)), "reward": np.arange(3.0)})
    with pytest.raises(ValueError, match=r"rows\['reward'\] has shape \(2,\); expected \(3,\)"):
        buf.add_batch({"obs": np.zeros((3, 2)), "reward": np.arange(2.0)})
    assert len(buf) == 0 and buf.ptr == 0 and not buf.arrays["obs"].any()
