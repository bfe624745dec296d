"""Algorithm 1 end to end on the smoke preset, and the properties the methods rely on."""

from __future__ import annotations

import re

import jax
import numpy as np
import pytest

from cosil.coadapt.config import METHODS
from cosil.coadapt.learner import individual_step
from cosil.coadapt.loop import CoDesignRun, Hooks
from cosil.coadapt.presets import make_config
from cosil.runs.cache import cached_expert, expert_cache_path


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """One expert cache for the module: each robot's expert is trained once (its cache key
    does not depend on the method or the run sizes the tests vary)."""
    return tmp_path_factory.mktemp("cache")


def quiet(_msg: str) -> None:
    pass


def smoke(robot: str, method: str, cache, **overrides):
    config = make_config(robot, method, "smoke", cache_dir=str(cache), **overrides)
    return CoDesignRun(config, Hooks(log=quiet, expert=lambda: cached_expert(config, quiet)))


def leaves_equal(a, b) -> bool:
    return all(
        np.array_equal(x, y)
        for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True)
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    "robot, method",
    [("halfcheetah", m) for m in METHODS] + [(r, "cosil") for r in ("walker", "humanoid", "go1")],
)
def test_smoke_preset_runs_end_to_end(robot, method, cache):
    # Every method on one robot, every robot with CoSIL: the methods differ only in their
    # config, the robots only in their environment.
    episodes, lines = [], []
    run = smoke(robot, method, cache)
    run.hooks.episode = episodes.append
    run.hooks.log = lines.append
    compiled = individual_step._cache_size()  # jit's count of its compiled variants
    designs = run.run()
    c = run.config
    assert run.progress.done
    # The env step compiles at most 5 ways a run: no update and update for the expert's agent
    # and the run's, and update with imitation (the next action is always computed, SAIL and
    # D go in only where used). Fewer where an earlier test compiled the same shapes.
    assert individual_step._cache_size() - compiled <= 5
    assert [d.design_id for d in designs] == list(
        range(c.schedule.bootstrap_designs + c.schedule.designs)
    )
    assert [d.phase for d in designs] == ["bootstrap"] * c.schedule.bootstrap_designs + [
        "optimised"
    ] * c.schedule.designs
    assert len(episodes) == len(designs) * c.schedule.episodes_per_design
    space = run.env.design_space
    for d in designs:
        assert np.all(d.design >= space.low) and np.all(d.design <= space.high)
        assert np.isfinite(d.score)
        assert d.score == pytest.approx(max(d.env_returns))  # 3 episodes: the best 20% is 1
    assert len({tuple(d.design) for d in designs}) == len(designs)
    assert all(d.optimiser["evaluations"] > 0 for d in designs if d.phase == "optimised")
    uses_il = method != "coadapt"
    assert (run.D is not None) == uses_il
    # Bootstrap designs are plain SAC for every method: no imitation return there.
    boot = c.schedule.bootstrap_designs
    assert all((e.il_return is not None) == (uses_il and e.design_id >= boot) for e in episodes)
    # Between designs the log says what runs, then what it did and how long each step took.
    for d in designs[1:]:
        assert f"design {d.design_id}: preparing (population updates, design choice)" in lines
        (done,) = [m for m in lines if m.startswith(f"design {d.design_id} ({d.phase}): ")]
        assert re.search(r"\d+ population updates in \d+ s", done), done
        if d.phase == "optimised":
            evaluations = d.optimiser["evaluations"]
            assert f"{c.design.optimiser} chose it ({evaluations} evaluations) in " in done
        assert ("SAIL critic pre-trained" in done) == (uses_il and d.design_id >= boot)


def test_coadapt_never_builds_imitation_parts(tmp_path):
    run = smoke("halfcheetah", "coadapt", tmp_path / "cache")  # its own cache: none is made
    run.run()
    assert not run.learner.use_il
    assert run.individual.sail is None and run.D is None and run.expert is None
    assert set(run.population.critic) == {"rl"}
    assert not expert_cache_path(run.config).exists()  # no expert was trained


@pytest.mark.parametrize("method", ["cosil-no-update", "coil", "cosil"])
def test_only_cosil_replaces_the_demonstrations_by_better_own_episodes(method, cache):
    run = smoke("halfcheetah", method, cache)
    run.D, run.expert = cached_expert(run.config, quiet)
    run.D.returns[:] = -1e9  # every own episode is better than these demonstrations
    initial = [e.copy() for e in run.D.episodes]
    run.run()
    kept = [any(np.array_equal(e, d) for d in initial) for e in run.D.episodes]
    if method == "cosil":
        assert run.demo_replacements > 0
        assert np.sum(run.D.returns > -1e9) == run.demo_replacements
        assert kept.count(False) == run.demo_replacements
    else:  # the no-update methods keep D^E as it was, though every own episode beats it
        assert run.demo_replacements == 0
        np.testing.assert_array_equal(run.D.returns, -1e9)
        assert len(run.D.episodes) == len(initial)
        assert all(np.array_equal(a, b) for a, b in zip(run.D.episodes, initial, strict=True))


def test_design_change_reinitialises_the_individual_from_the_population(cache):
    run = smoke("walker", "cosil", cache)
    trained, seen = [], []
    run.hooks.design = lambda record, policy: trained.append(policy)

    def boundary(run, design_end):
        if design_end and run.progress.opened:  # a new design was just opened
            individual = run.individual.agent
            seen.append(
                (
                    leaves_equal(individual.replace(rng=run.population.rng), run.population),
                    leaves_equal(trained[-1], run.population.policy),
                    np.array_equal(individual.rng, run.population.rng),
                )
            )
        return False

    run.hooks.boundary = boundary
    run.run()
    # At each new design the individual agent (policy and both critics) equals the population
    # agent, which the offline updates moved away from the policy trained online; its random
    # key is its own, so it does not replay the population agent's random numbers.
    assert len(seen) == run.total_designs - 1
    assert all(copied and not same and not same_key for copied, same, same_key in seen)


def test_each_own_episode_is_offered_to_the_demonstrations_once(cache):
    # E a multiple of demo_update_every: the last periodic update coincides with the design
    # change, where the same recent episodes must not be offered again (D would hold copies).
    run = smoke(
        "halfcheetah", "cosil", cache,
        episodes_per_design=4, demo_update_every=2, demo_candidates=2, demo_update_fraction=0.5,
    )  # fmt: skip
    run.D, run.expert = cached_expert(run.config, quiet)
    run.D.returns[:] = -1e9
    offered, update = [], run.D.update

    def recording_update(episodes, returns, fraction):
        offered.extend(episodes)
        return update(episodes, returns, fraction)

    run.D.update = recording_update
    run.run()
    assert len(offered) >= run.config.schedule.designs * run.config.schedule.episodes_per_design
    assert not any(a is b for i, a in enumerate(offered) for b in offered[i + 1 :])
    stored = run.D.episodes
    assert not any(np.array_equal(a, b) for i, a in enumerate(stored) for b in stored[i + 1 :])


def test_population_updates_use_a_pretrained_sail_critic(cache):
    run = smoke("walker", "cosil", cache)
    initial = jax.tree_util.tree_map(np.array, run.individual.sail)
    calls, population_updates = [], run.learner.population_updates

    def recording(population, sail, *args, imitate):
        calls.append((imitate, imitate and leaves_equal(sail, initial)))
        return population_updates(population, sail, *args, imitate=imitate)

    run.learner.population_updates = recording
    run.run()
    # Before each imitating design (here every design after the one bootstrap design) the
    # population learns Q_IL from a critic already pre-trained on P against D, never from its
    # random initialisation (the bootstrap designs never train it).
    assert run.config.schedule.bootstrap_designs == 1
    assert calls == [(True, False)] * (run.total_designs - 1)


def test_optimised_design_beats_random_designs_on_the_surrogate(cache):
    run = smoke("halfcheetah", "cosil", cache, pso_particles=200, pso_iterations=60)
    run.run()
    objective = run.surrogate()
    design, phase, info, split = run.optimise_design(objective)
    assert split is None  # a given objective is not split
    assert phase == "optimised"
    space = run.env.design_space
    random_designs = np.random.default_rng(0).uniform(space.low, space.high, (1000, space.shape[0]))
    best_random = float(np.max(objective(jax.numpy.asarray(random_designs, np.float32))))
    chosen = float(objective(jax.numpy.asarray(design[None], np.float32))[0])
    assert chosen >= best_random - 1e-4 * abs(best_random)
    assert np.all(design >= space.low) and np.all(design <= space.high)


def test_alternating_random_designs(cache):
    run = smoke("halfcheetah", "coadapt", cache, designs=3, alternate_random=True)
    phases = [d.phase for d in run.run()]
    assert phases == ["bootstrap", "optimised", "random", "optimised"]
    assert [d.optimiser is None for d in run.designs] == [True, False, True, False]


@pytest.mark.parametrize(
    "field, value, message",
    [  # numeric fields: every declared range is checked in test_config_ranges.py
        ("optimiser", "bayes", "optimiser = 'bayes' is not allowed; choose one of "
         "['pso', 'random', 'cmaes']"),
        ("markers", ("hand",), "markers = ('hand',) is not allowed; choose a non-empty subset "
         "of ('foot', 'knee') for walker"),
        ("reward_norm_shift", float("nan"), "reward_norm_shift = nan is not allowed; it must be "
         "a finite number"),
    ],
)  # fmt: skip
def test_bad_config_values_name_field_value_and_allowed(field, value, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        make_config("walker", "cosil", "smoke", **{field: value})


def test_reward_normalisation_options_reach_both_streams(cache):
    run = smoke("walker", "cosil", cache, reward_norm_scale=10.0, reward_norm_shift=1.0)
    for norm in (run.learner.sac.rl_norm, run.learner.sac.il_norm):
        assert (norm.mode, norm.scale, norm.shift) == ("running", 10.0, 1.0)


def test_method_presets():
    assert make_config("walker", "coadapt").sac.omega == 0.0
    coil = make_config("walker", "coil")
    assert (coil.sac.omega, coil.design.omega_opt, coil.imitation.update_demos) == (1.0, 1.0, False)
    cosil_cfg = make_config("walker", "cosil")
    assert (cosil_cfg.sac.omega, cosil_cfg.schedule.episodes_per_design) == (0.2, 200)
    assert cosil_cfg.imitation.demos == 20
    assert make_config("humanoid", "cosil").imitation.markers == ("foot", "hand")
    assert make_config("go1", "cosil").schedule.max_episode_steps == 600
    with pytest.raises(ValueError, match="robot = 'dog'"):
        make_config("dog")
    with pytest.raises(ValueError, match="coadapt uses omega = 0"):
        make_config("walker", "coadapt", omega=0.2)


def test_demo_update_every_0_updates_only_at_design_changes(cache):
    """``--demo-update-every 0``: no periodic update within a design (the design change still
    re-selects D, in ``_open_design``)."""
    run = smoke("halfcheetah", "cosil", cache, demo_update_every=0)
    run.progress.design_id = run.config.schedule.bootstrap_designs
    periodic = smoke("halfcheetah", "cosil", cache, demo_update_every=1)
    periodic.progress.design_id = run.progress.design_id
    for episode in range(1, 5):
        run.progress.design_episode = periodic.progress.design_episode = episode
        assert not run._demo_update_due() and periodic._demo_update_due()


def test_reset_il_norm_restarts_the_imitation_statistics_at_each_design_change(cache):
    """``--reset-il-norm``: after the SAIL critic is pre-trained anew, the population's r_IL
    statistics hold only what the population updates since then folded in (and the run goes
    on: the fresh state is donated like any other)."""
    counts = {}
    for reset in (False, True):
        run = smoke("walker", "cosil", cache, reset_il_norm=reset)
        run.run()
        counts[reset] = int(run.population.norm["il"].count_words[0])
    batch, pop = run.config.sac.batch_size, run.config.schedule.pop_updates
    assert counts[True] == pop * batch  # the last design's population updates only
    assert counts[False] > counts[True]


@pytest.mark.parametrize("surrogate_states", ["candidate", "replay"])
def test_every_design_choice_checks_the_surrogate_against_the_designs_so_far(
    surrogate_states, cache
):
    run = smoke("walker", "coadapt", cache, designs=3, surrogate_states=surrogate_states)
    rows = []
    run.hooks.episode = rows.append
    designs = run.run()
    boot = run.config.schedule.bootstrap_designs
    for d in designs[boot:]:
        record = d.surrogate
        assert record["surrogate_rank_n"] == d.design_id  # every design trained before it
        corr = record["surrogate_rank_corr"]
        if d.design_id < 3:
            assert corr is None  # undefined below 3 designs
        assert corr is None or -1.0 <= corr <= 1.0
        own = [r.diagnostics["surrogate_rank_corr"] for r in rows if r.design_id == d.design_id]
        assert own and all(v == corr for v in own)  # diagnostics.csv carries it per episode
    assert any(d.surrogate["surrogate_rank_corr"] is not None for d in designs[boot:])
