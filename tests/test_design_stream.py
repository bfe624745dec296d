"""The design search draws from a random stream of its own: a seed's random designs do not
depend on how training went, so runs that differ only in a training setting are paired on the
same bodies; a checkpoint carries the stream, and one written before it had one continues on
its single stream."""

from __future__ import annotations

import numpy as np

from cosil.coadapt.loop import CoDesignRun
from cosil.coadapt.presets import make_config
from cosil.runs.checkpoint import generator_from_state
from cosil.runs.state import restore_run, run_state


def smoke_run(**overrides) -> CoDesignRun:
    return CoDesignRun(make_config("walker", "coadapt", "smoke", **overrides))


def random_designs(run: CoDesignRun, n: int = 3) -> list[np.ndarray]:
    return [run._next_design()[0] for _ in range(n)]  # a bootstrap design each time


def test_training_draws_leave_the_random_designs_as_they_were() -> None:
    a, b = smoke_run(), smoke_run()
    b.rng.random(1000)  # training drew more: other episode lengths, another reward scale
    assert np.array_equal(a.design, b.design)
    for da, db in zip(random_designs(a), random_designs(b), strict=True):
        assert np.array_equal(da, db)
    # and the streams differ: designs are not drawn from the learning stream's numbers
    c = smoke_run()
    low, high = c.env.design_space.low, c.env.design_space.high
    from_learning = low + np.random.default_rng(c.config.seed).random(c.design_dim) * (high - low)
    assert not np.allclose(c.design, from_learning)


def test_a_checkpoint_carries_the_design_stream() -> None:
    a = smoke_run()
    random_designs(a, 2)
    state = run_state(a)
    b = smoke_run()
    restore_run(b, state, {})
    assert b.design_rng is not b.rng
    for da, db in zip(random_designs(a), random_designs(b), strict=True):
        assert np.array_equal(da, db)


def test_a_checkpoint_without_a_design_stream_goes_on_with_its_one_stream() -> None:
    a = smoke_run()
    state = run_state(a) | {"design_rng": None}  # as a run of cosil 0.6 wrote it
    b = smoke_run()
    restore_run(b, state, {})
    assert b.design_rng is b.rng
    learning = generator_from_state(state["rng"])  # the stream it continues on
    low, high = b.env.design_space.low, b.env.design_space.high
    expected = low + learning.random(b.design_dim) * (high - low)
    assert np.array_equal(b._next_design()[0], expected)
    assert run_state(b)["design_rng"] is None  # and it stays so at its next checkpoint
