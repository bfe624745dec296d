"""Demonstration set and the Sec. 3.6 replacement heuristic on hand-made returns."""

from __future__ import annotations

import numpy as np
import pytest

from cosil.imitation.demos import Demonstrations


def episodes(values, t: int = 4, f: int = 3):
    return [np.full((t, f), v, np.float32) for v in values]


def test_replaces_worst_with_better_candidates_only():
    d = Demonstrations(episodes(range(10)), np.arange(10.0))
    # k = int(0.3 * 10) = 3 pairs: (100 vs 0) yes, (5 vs 1) yes, (1.5 vs 2) no
    n = d.update(episodes([5, -1, 100, 1.5]), [5.0, -1.0, 100.0, 1.5], fraction=0.3)
    assert n == 2 and len(d) == 10
    assert sorted(d.returns.tolist()) == [2, 3, 4, 5, 5, 6, 7, 8, 9, 100]
    # the episode data moved with the returns
    for ep, r in zip(d.episodes, d.returns, strict=True):
        assert ep[0, 0] == r
    feat, nxt = d.transitions()
    assert feat.shape == (10 * 3, 3) and nxt.shape == feat.shape
    assert 100.0 in feat[:, 0] and 0.0 not in feat[:, 0] and 1.0 not in feat[:, 0]


def test_at_most_fraction_replaced_and_size_fixed():
    d = Demonstrations(episodes(range(10)), np.arange(10.0))
    n = d.update(episodes([50] * 8), [50.0] * 8, fraction=0.3)
    assert n == 3 and len(d) == 10 and np.sum(d.returns == 50) == 3
    d = Demonstrations(episodes(range(3)), np.arange(3.0))
    assert d.update(episodes([99]), [99.0], fraction=0.3) == 0  # int(0.9) = 0
    d = Demonstrations(episodes(range(10)), np.arange(10.0))
    assert d.update(episodes([-5, -6]), [-5.0, -6.0]) == 0  # nothing better
    assert d.returns.tolist() == list(range(10))


def test_transitions_stay_within_episodes_and_sampling():
    eps = [np.arange(5)[:, None].repeat(2, 1) + 100 * i for i in range(3)]
    d = Demonstrations(eps, [0.0, 1.0, 2.0])
    feat, nxt = d.transitions()
    assert feat.shape == (12, 2)
    np.testing.assert_array_equal(nxt - feat, 1)  # never pairs the end of one with the next
    s = d.sample(np.random.default_rng(0), 64, k=3)
    assert s["feat"].shape == (3, 64, 2)
    np.testing.assert_array_equal(s["next_feat"] - s["feat"], 1)


def test_bad_input_raises_before_changes():
    with pytest.raises(ValueError, match="returns"):
        Demonstrations(episodes(range(2)), [1.0])
    d = Demonstrations(episodes(range(10)), np.arange(10.0))
    with pytest.raises(ValueError, match="shape"):
        d.update([np.zeros((4, 3)), np.zeros((4, 7))], [100.0, 100.0])
    assert d.returns.tolist() == list(range(10))
    with pytest.raises(ValueError, match="fraction"):
        d.update(episodes([1]), [1.0], fraction=1.5)
