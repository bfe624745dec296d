"""design_score: mean of the best 20% of a design's episode returns."""

from __future__ import annotations

import numpy as np
import pytest

from cosil.coadapt.score import design_score


def test_ten_returns_mean_of_best_two() -> None:
    returns = [3.0, -1.0, 10.0, 7.0, 2.0, 0.0, 9.0, 4.0, 1.0, 5.0]
    assert design_score(returns) == pytest.approx((10.0 + 9.0) / 2)


def test_counts_round_up_and_at_least_one() -> None:
    assert design_score([5.0]) == 5.0
    assert design_score([1.0, 2.0, 3.0]) == 3.0  # ceil(0.6) = 1
    assert design_score(np.arange(15.0)) == pytest.approx((14 + 13 + 12) / 3)  # 0.2*15 -> 3
    assert design_score(np.arange(7.0)) == pytest.approx((6 + 5) / 2)  # ceil(1.4) = 2
    assert design_score([1.0, 2.0, 3.0, 4.0], top_fraction=1.0) == 2.5
    assert design_score(np.arange(10.0), top_fraction=0.3) == pytest.approx(8.0)


@pytest.mark.parametrize(
    "returns,match",
    [([], "non-empty"), ([[1.0, 2.0]], "1-D"), ([1.0, float("nan")], r"returns\[1\]")],
)
def test_bad_returns(returns, match) -> None:
    with pytest.raises(ValueError, match=match):
        design_score(returns)


@pytest.mark.parametrize("frac", [0.0, -0.1, 1.5, True, "0.2"])
def test_bad_fraction(frac) -> None:
    with pytest.raises(ValueError, match="top_fraction"):
        design_score([1.0, 2.0], top_fraction=frac)
