"""The report's across-seed statistics on crafted inputs whose answers are known by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosil.analysis import exploration, intervals, summary
from cosil.analysis.results import DesignRecord, RunData

REPS = 300  # enough for stable percentiles on these tiny samples, and fast


def make_run(
    designs: list[tuple[str, tuple[float, ...], list[float]]],
    method: str = "cosil",
    seed: int = 0,
) -> RunData:
    """A run from (phase, design vector, episode returns) per design, in order."""
    records, ids, returns = [], [], []
    for did, (phase, vector, rets) in enumerate(designs):
        ids += [did] * len(rets)
        returns += rets
        records.append(
            DesignRecord(did, vector, float(max(rets)), None, len(rets), len(ids), phase, None)
        )
    n = len(ids)
    return RunData(
        path=Path(f"/runs/{method}-s{seed}"),
        config={"robot": "halfcheetah", "method": method, "seed": seed},
        status="completed",
        design_id=np.array(ids, dtype=np.int64),
        episode=np.arange(n, dtype=np.int64),
        env_return=np.array(returns, dtype=float),
        il_return=np.full(n, np.nan),
        episode_length=np.full(n, 10, dtype=np.int64),
        unstable=np.zeros(n, dtype=bool),
        wall_time=np.arange(n, dtype=float),
        designs=tuple(records),
        start_time=None,
    )


# ----------------------------------------------------------------------------- intervals
def test_iqm_is_the_mean_of_the_middle_half_and_its_interval_brackets_it() -> None:
    est = intervals.iqm([8, 1, 7, 2, 6, 3, 5, 4], reps=REPS)
    assert est["value"] == pytest.approx(np.mean([3, 4, 5, 6]))  # 4.5, not affected by order
    assert est["n"] == 8
    assert 1 <= est["low"] < est["value"] < est["high"] <= 8
    outlier = intervals.iqm([1, 2, 3, 4, 5, 6, 7, 1000], reps=REPS)
    assert outlier["value"] == pytest.approx(4.5)  # the trimmed mean ignores the outlier
    assert intervals.iqm([1, 2, 3, 4], reps=REPS, seed=3) == intervals.iqm(
        [1, 2, 3, 4], reps=REPS, seed=3
    )  # seeded: reproducible


def test_one_seed_gives_a_value_but_no_interval() -> None:
    est = intervals.iqm([3.0], reps=REPS)
    assert est == {"value": 3.0, "low": None, "high": None, "n": 1}
    assert intervals.iqm([], reps=REPS)["value"] is None
    poi = intervals.probability_of_improvement([2.0], [1.0, 3.0], reps=REPS)
    assert poi["value"] == pytest.approx(0.5) and poi["low"] is None
    with pytest.raises(ValueError, match="reps"):
        intervals.iqm([1, 2], reps=0)


@pytest.mark.parametrize("estimate", ["iqm", "mean_interval", "probability_of_improvement"])
def test_intervals_depend_on_their_seed_only_not_on_numpy_global_state(estimate: str) -> None:
    # rliable resamples with numpy's global RNG: without seeding it, the interval would follow
    # whatever the process drew before.
    x = np.linspace(0.0, 1.0, 13) ** 2
    args = (x, x[::-1] + 0.1) if estimate == "probability_of_improvement" else (x,)
    found = []
    for global_seed in (1, 2):
        np.random.seed(global_seed)
        before = np.random.get_state()[1].copy()
        found.append(getattr(intervals, estimate)(*args, reps=200, seed=5))
        np.testing.assert_array_equal(np.random.get_state()[1], before)  # put back
    assert found[0] == found[1]
    assert getattr(intervals, estimate)(*args, reps=200, seed=6) != found[0]


def test_probability_of_improvement_is_one_for_dominating_and_half_for_identical() -> None:
    better = intervals.probability_of_improvement([10, 11, 12, 13], [1, 2, 3, 4], reps=REPS)
    assert better["value"] == 1.0 and better["low"] == 1.0 and better["high"] == 1.0
    worse = intervals.probability_of_improvement([1, 2, 3, 4], [10, 11, 12, 13], reps=REPS)
    assert worse["value"] == 0.0
    same = intervals.probability_of_improvement([1, 2, 3, 4], [1, 2, 3, 4], reps=REPS)
    assert same["value"] == pytest.approx(0.5)
    assert same["low"] < 0.5 < same["high"]
    # One of x's four runs beats all of y's, the others lose to all: P = 1/4.
    quarter = intervals.probability_of_improvement([9, 0, 0, 0], [1, 2, 3], reps=REPS)
    assert quarter["value"] == pytest.approx(0.25)


def test_score_intervals_per_method_and_over_coadapt() -> None:
    def runs(method: str, best: list[float]) -> list[RunData]:
        return [
            make_run(
                [
                    ("bootstrap", (0.0,), [0.0]),
                    ("optimised", (0.5,), [b]),
                    ("optimised", (1,), [1]),
                ],
                method,
                seed,
            )
            for seed, b in enumerate(best)
        ]

    data = summary.score_intervals(
        {"coadapt": runs("coadapt", [2, 3, 4, 5]), "cosil": runs("cosil", [6, 7, 8, 9])},
        reps=REPS,
    )
    cosil = data["methods"]["cosil"]
    assert cosil["best_per_run"] == [6, 7, 8, 9] and cosil["final_per_run"] == [1, 1, 1, 1]
    assert cosil["best_iqm"]["value"] == pytest.approx(7.5)
    assert cosil["final_iqm"]["value"] == pytest.approx(1.0)
    assert data["baseline"] == "coadapt" and list(data["improvement"]) == ["cosil"]
    assert data["improvement"]["cosil"]["best"]["value"] == 1.0
    assert data["improvement"]["cosil"]["final"]["value"] == pytest.approx(0.5)
    no_base = summary.score_intervals({"cosil": runs("cosil", [1, 2])}, reps=REPS)
    assert no_base["improvement"] == {} and no_base["baseline"] is None


# ----------------------------------------------------------------------------- drop
def test_design_change_drop_by_hand() -> None:
    run = make_run(
        [
            ("bootstrap", (0.0,), [1, 2, 3, 4]),
            ("bootstrap", (0.1,), [10, 20, 30, 40]),  # into a bootstrap design: skipped
            ("optimised", (0.2,), [5, 7, 100, 100]),
            ("optimised", (0.3,), [-50, -30, 0, 0]),
        ]
    )
    drop = summary.run_design_drop(run, k=2)
    assert drop["k"] == 2
    assert [(c["from"], c["to"]) for c in drop["changes"]] == [(1, 2), (2, 3)]
    first, second = drop["changes"]
    # design 1's last two (30, 40) -> design 2's first two (5, 7)
    assert first["prev_mean"] == 35 and first["new_mean"] == 6
    assert first["difference"] == -29 and first["ratio"] == pytest.approx(6 / 35)
    # design 2's last two (100, 100) -> design 3's first two (-50, -30)
    assert second["difference"] == -140 and second["ratio"] == pytest.approx(-0.4)
    assert drop["mean_difference"] == pytest.approx((-29 - 140) / 2)
    # the ratio of the means: (6 - 40) / (35 + 100), not the mean of 6/35 and -0.4
    assert drop["mean_ratio"] == pytest.approx((6 - 40) / (35 + 100))
    # k larger than the run's designs: lowered to 4 episodes per design
    assert summary.run_design_drop(run, k=10)["changes"][0]["difference"] == pytest.approx(
        np.mean([5, 7, 100, 100]) - 25
    )


def test_design_change_drop_skips_short_designs_and_non_positive_ratios() -> None:
    run = make_run(
        [
            ("optimised", (0.0,), [0, 0, 0]),
            ("optimised", (0.1,), [5, 5, 5]),
            ("optimised", (0,), [1]),
        ]
    )
    drop = summary.run_design_drop(run, k=2)
    assert drop["k"] == 1  # the last design has one episode: k lowered for the whole run
    assert [c["ratio"] for c in drop["changes"]] == [None, pytest.approx(0.2)]
    assert drop["mean_ratio"] == pytest.approx((5 + 1) / (0 + 5))  # every change counts
    per_method = summary.design_drop(
        {"cosil": [run, make_run([("optimised", (0.0,), [1, 2])], seed=1)]}, k=2, reps=REPS
    )
    entry = per_method["methods"]["cosil"]
    assert len(entry["per_run"]) == 1  # a run without a design change is left out
    assert entry["n_changes"] == 2
    assert entry["difference"]["value"] == pytest.approx((5 - 4) / 2)
    assert entry["difference"]["low"] is None  # one run: no interval
    with pytest.raises(ValueError, match="drop_episodes"):
        summary.run_design_drop(run, k=0)


# ----------------------------------------------------------------------------- exploration
def test_exploration_counts_distinct_designs_spread_and_bound_hits() -> None:
    bounds = ([0.0, 10.0], [1.0, 20.0])
    run = make_run(
        [
            ("bootstrap", (0.5, 15.0), [1]),
            ("optimised", (0.0, 20.0), [1]),  # both on a bound
            ("optimised", (0.0, 20.0), [1]),  # a repeat: not distinct
            ("optimised", (1.0, 15.0), [1]),  # one on a bound
            ("optimised", (0.5 + 1e-9, 15.0), [1]),  # the bootstrap design within tolerance
        ]
    )
    ex = exploration.run_exploration(run, bounds)
    assert ex["designs"] == 4 and ex["designs_all"] == 5
    assert ex["distinct"] == 3 and ex["distinct_all"] == 3
    assert ex["on_bound"] == 5 and ex["on_bound_fraction"] == pytest.approx(5 / 8)
    u = np.array([[0, 1], [0, 1], [1, 0.5], [0.5, 0.5]])
    pairs = [np.linalg.norm(u[i] - u[j]) for i in range(4) for j in range(i + 1, 4)]
    assert ex["mean_pairwise_distance"] == pytest.approx(np.mean(pairs))
    np.testing.assert_allclose(ex["param_std"], u.std(axis=0), atol=1e-8)
    per_method = exploration.exploration({"cosil": [run, run]}, bounds, ["a", "b"])
    assert per_method["methods"]["cosil"]["on_bound"] == {"mean": 5.0, "std": 0.0}
    assert exploration.exploration({"cosil": [run]}, None)["note"].startswith("design box")
    assert exploration.count_distinct(np.array([[0.0], [1e-7], [2e-6]])) == 2


def test_exploration_counts_parameters_within_two_percent_of_a_bound() -> None:
    bounds = ([0.0, 10.0], [1.0, 20.0])
    run = make_run(
        [
            ("bootstrap", (0.0, 10.0), [1]),  # bootstrap: not counted
            ("optimised", (0.015, 19.9), [1]),  # both within 2% of the range, neither on it
            ("optimised", (0.03, 15.0), [1]),  # 3% away: not near
            ("optimised", (1.0, 10.1), [1]),  # on the upper bound, and 1% from the lower
        ]
    )
    ex = exploration.run_exploration(run, bounds)
    assert ex["on_bound"] == 1 and ex["on_bound_fraction"] == pytest.approx(1 / 6)
    assert ex["near_bound"] == 4 and ex["near_bound_fraction"] == pytest.approx(4 / 6)
    per_method = exploration.exploration({"cosil": [run]}, bounds)
    assert per_method["near_bound"] == exploration.NEAR_BOUND == 0.02
    assert per_method["methods"]["cosil"]["near_bound_fraction"]["mean"] == pytest.approx(4 / 6)


def test_run_scores_give_the_mean_of_the_optimised_designs_and_the_final_one() -> None:
    run = make_run(
        [
            ("bootstrap", (0.0,), [500.0]),  # the best, but no optimised design
            ("optimised", (0.1,), [100.0]),
            ("optimised", (0.2,), [300.0]),
            ("optimised", (0.3,), [200.0]),
        ]
    )
    assert summary.run_scores(run) == {"best": 500.0, "mean": 200.0, "final": 200.0}
    assert summary.run_scores(run, include_bootstrap=False)["best"] == 300.0
    only_bootstrap = make_run([("bootstrap", (0.0,), [5.0])])
    assert summary.run_scores(only_bootstrap) == {"best": 5.0, "mean": None, "final": 5.0}
    iv = summary.score_intervals({"cosil": [run, only_bootstrap]}, reps=REPS)
    entry = iv["methods"]["cosil"]
    assert entry["mean_per_run"] == [200.0, None]
    assert entry["mean_iqm"]["value"] == 200.0 and entry["mean_iqm"]["n"] == 1


# Values with ties (a coarse grid) and without, 1 to 12 runs.
_samples = st.lists(
    st.one_of(st.integers(-5, 5).map(float), st.floats(-1e3, 1e3, allow_nan=False)),
    min_size=1,
    max_size=12,
)


@settings(max_examples=200, deadline=None)
@given(x=_samples, y=_samples)
def test_the_statistics_equal_rliables_to_the_last_bit(x, y):
    from rliable import metrics

    a, b = np.array(x)[:, None], np.array(y)[:, None]
    assert intervals.iqm_statistic(a) == metrics.aggregate_iqm(a)
    assert intervals.mean_statistic(a) == metrics.aggregate_mean(a)
    assert intervals.improvement_statistic(a, b) == metrics.probability_of_improvement(a, b)
    assert intervals.improvement_statistic(a, a) == 0.5


def test_an_interval_equals_rliables_own_with_its_metric(monkeypatch):
    """The same bootstrap, evaluated with rliable's own metric functions: the same interval."""
    from rliable import metrics

    rng = np.random.default_rng(3)
    x, y = rng.normal(size=7).round(1), rng.normal(size=5).round(1)
    ours = intervals.iqm(x, reps=REPS), intervals.probability_of_improvement(x, y, reps=REPS)
    monkeypatch.setattr(intervals, "iqm_statistic", metrics.aggregate_iqm)
    monkeypatch.setattr(intervals, "improvement_statistic", metrics.probability_of_improvement)
    theirs_iqm = intervals.iqm(x, reps=REPS)
    theirs_poi = intervals.probability_of_improvement(x, y, reps=REPS)
    assert ours == (theirs_iqm, theirs_poi)
