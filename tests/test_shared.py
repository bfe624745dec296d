"""Shared bootstrap designs: computed once, adopted by every method, bit for bit the same."""

from __future__ import annotations

import dataclasses
import json

from test_session import assert_same_results

from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.presets import make_config
from cosil.runs.cache import BOOTSTRAP_FIELDS, EXPERT_FIELDS, bootstrap_dir, expert_cache_path
from cosil.runs.session import train


def designs(run_dir):
    return [json.loads(line) for line in (run_dir / "designs.jsonl").read_text().splitlines()]


def test_shared_bootstrap_is_computed_once_and_changes_nothing(tmp_path):
    cache = str(tmp_path / "cache")
    own = train(
        make_config("halfcheetah", "cosil", "smoke", cache_dir=cache, share_bootstrap=False),
        tmp_path / "own",
        interactive=False,
    ).run_dir.path
    assert not (tmp_path / "cache" / "bootstrap").exists()
    shared = train(
        make_config("halfcheetah", "cosil", "smoke", cache_dir=cache), tmp_path / "shared",
        interactive=False,
    ).run_dir.path  # fmt: skip
    coadapt = train(
        make_config("halfcheetah", "coadapt", "smoke", cache_dir=cache), tmp_path / "coadapt",
        interactive=False,
    ).run_dir.path  # fmt: skip
    assert_same_results(own, shared)
    boots = [p for p in (tmp_path / "cache" / "bootstrap").iterdir() if p.is_dir()]
    assert len(boots) == 1  # one bootstrap for both methods
    n_boot = make_config("halfcheetah", "cosil", "smoke").bootstrap_designs
    assert designs(coadapt)[:n_boot] == designs(shared)[:n_boot]
    assert "bootstrap designs from the shared run" in (shared / "log.txt").read_text()


# Fields that cannot change what the bootstrap designs or the expert compute or record. A new
# config field must be put here or in the cache key, so a cache is never reused by mistake.
BOOTSTRAP_INDEPENDENT = {
    "method", "preset", "designs", "omega", "omega_opt", "demos", "update_demos",
    "demo_update_every", "demo_update_fraction", "demo_candidates", "expert_episodes",
    "sail_pretrain_updates", "sail_batch_size", "sail_hidden", "sail_lr", "sail_weight_decay",
    "gradient_penalty", "sail_prior", "optimiser", "pso_particles", "pso_iterations", "pso_c1",
    "pso_c2", "pso_w", "random_samples", "start_states", "alternate_random",
    "checkpoint_minutes", "cache_dir", "share_bootstrap",
}  # fmt: skip
EXPERT_INDEPENDENT = BOOTSTRAP_INDEPENDENT - {"demos", "expert_episodes"} | {
    "bootstrap_designs", "episodes_per_design", "pop_updates", "individual_p_fraction",
    "buffer_capacity", "score_top_fraction",
}  # fmt: skip


def test_every_config_field_is_in_the_cache_keys_or_declared_independent():
    names = {f.name for f in dataclasses.fields(CoDesignConfig)}
    assert names - set(BOOTSTRAP_FIELDS) == BOOTSTRAP_INDEPENDENT
    assert names - set(EXPERT_FIELDS) == EXPERT_INDEPENDENT
    base = make_config("walker", "cosil", "smoke")
    for name in ("reward_norm_shift", "score_top_fraction"):
        changed = dataclasses.replace(base, **{name: 0.5})
        assert bootstrap_dir(changed) != bootstrap_dir(base), name
    assert expert_cache_path(dataclasses.replace(base, reward_norm_scale=10.0)) != (
        expert_cache_path(base)
    )
    assert bootstrap_dir(dataclasses.replace(base, omega=0.5)) == bootstrap_dir(base)
