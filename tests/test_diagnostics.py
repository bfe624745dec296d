"""The episode's diagnostics accumulator: sums and counts per key, read once at the end."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil.coadapt import diagnostics
from cosil.coadapt.diagnostics import UPDATE_KEYS, accumulate, episode_means, zeros


def _calls(rng: np.random.Generator, n: int) -> list[dict[str, np.float32]]:
    """n update calls' metrics; the il keys only in some (as a bootstrap design reports)."""
    out = []
    for i in range(n):
        keys = UPDATE_KEYS if i % 3 else [k for k in UPDATE_KEYS if "il" not in k]
        out.append({k: np.float32(rng.normal() * 10.0 ** rng.integers(-3, 4)) for k in keys})
    return out


def test_accumulate_sums_and_counts_each_key_in_float32_under_jit() -> None:
    calls = _calls(np.random.default_rng(0), 25)
    step = jax.jit(accumulate)
    acc = zeros()
    for metrics in calls:
        acc = step(acc, {k: jnp.asarray(v) for k, v in metrics.items()})
    sums, counts = np.asarray(acc)
    for i, key in enumerate(UPDATE_KEYS):
        expected = np.float32(0.0)
        for metrics in calls:  # float32 adds in call order, as the device makes them
            if key in metrics:
                expected = np.float32(expected + metrics[key])
        assert sums[i] == expected, key
        assert counts[i] == sum(key in m for m in calls), key


def test_episode_means_divide_and_leave_unreported_keys_none() -> None:
    acc = accumulate(zeros(), {"q_rl": jnp.float32(3.0), "policy_loss": jnp.float32(-1.0)})
    acc = accumulate(acc, {"q_rl": jnp.float32(5.0)})
    means = episode_means(acc)
    assert means["online_q_rl"] == pytest.approx(4.0)
    assert means["online_policy_loss"] == pytest.approx(-1.0)
    assert means["online_q_il"] is None
    assert set(means) == {f"online_{k}" for k in diagnostics.UPDATE_KEYS}
