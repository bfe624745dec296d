"""Shared bootstrap designs: computed once, adopted by every method, bit for bit the same."""

from __future__ import annotations

import json

from test_session import assert_same_results

import cosil
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.fields import leaves
from cosil.coadapt.presets import make_config
from cosil.runs.cache import bootstrap_dir, expert_cache_path, key_fields
from cosil.runs.lifecycle import train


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
    n_boot = make_config("halfcheetah", "cosil", "smoke").schedule.bootstrap_designs
    assert designs(coadapt)[:n_boot] == designs(shared)[:n_boot]
    assert "bootstrap designs from the shared run" in (shared / "log.txt").read_text()


#: The fields the cache keys hold, as the fields declare: a changed declaration (or a new field)
#: must be deliberate, so a cache is never reused by mistake.
COMMON = {
    "robot", "seed", "markers", "max_episode_steps", "random_steps", "update_every",
    "updates_per_step", "hidden_sizes", "lr", "gamma", "tau", "alpha", "auto_entropy",
    "target_entropy", "q_weight_decay", "grad_clip_norm", "batch_size", "rl_reward_scale",
    "log_std_min", "log_std_max", "reward_norm_mode", "reward_norm_scale", "reward_norm_shift",
    "reward_norm_eps", "design_bounds",
}  # fmt: skip
EXPERT = COMMON | {"expert_episodes", "demos"}
BOOTSTRAP = COMMON | {
    "bootstrap_designs", "episodes_per_design", "pop_updates", "individual_p_fraction",
    "buffer_capacity", "score_top_fraction",
}  # fmt: skip

#: Another valid value of the fields a generic change cannot make valid.
OTHER = {
    "robot": {"robot": "halfcheetah"},
    "method": {"method": "cosil-no-update", "update_demos": False},
    "preset": {"preset": "quick"},
    "markers": {"markers": ("foot", "knee")},
    "sail_betas": {"sail_betas": (0.6, 0.9)},
    "design_bounds": {"design_bounds": (0.5, 2.0)},
    "design_sequence": {"design_sequence": ((0.4, 0.45, 0.5, 0.2),) * 2},
}


def changed(leaf, value):
    """Another valid value of ``leaf`` (which now holds ``value``)."""
    if leaf.choices is not None:
        return next(c for c in leaf.choices if c != value)
    if value is None:
        return 10.0 if "float" in str(leaf.kind) else 20
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value * 0.5 if value else 0.5
    if isinstance(value, tuple):
        return (*value, value[-1])
    return value + "-other"


def test_cache_keys_hold_exactly_the_fields_that_declare_a_dependence():
    for kind, listed in (("expert", EXPERT), ("bootstrap", BOOTSTRAP)):
        keyed = set(key_fields(kind))
        assert keyed == listed, (
            f"the {kind} cache key holds {sorted(keyed - listed)} that {kind.upper()} in "
            f"tests/test_shared.py does not list, and lacks {sorted(listed - keyed)} that it "
            "lists: a new field that the cache depends on goes into that set (and changes "
            "every key of that kind, deliberately)"
        )
    base = make_config("walker", "cosil", "smoke")
    flat = base.to_dict()
    for leaf in leaves(CoDesignConfig):
        change = OTHER.get(leaf.name) or {leaf.name: changed(leaf, flat[leaf.name])}
        other = base.replace(**change)
        assert other.to_dict()[leaf.name] != flat[leaf.name], leaf.name
        expert_changed = expert_cache_path(other).name != expert_cache_path(base).name
        bootstrap_changed = bootstrap_dir(other).name != bootstrap_dir(base).name
        for kind, moved, listed in (
            ("expert", expert_changed, EXPERT),
            ("bootstrap", bootstrap_changed, BOOTSTRAP),
        ):
            assert moved == (leaf.name in listed), (
                f"field {leaf.name!r}: changing it {'changes' if moved else 'leaves'} the "
                f"{kind} cache key, but {kind.upper()} in tests/test_shared.py "
                f"{'does not list' if moved else 'lists'} it"
            )


def test_cache_keys_change_with_the_code_version(monkeypatch):
    base = make_config("walker", "cosil", "smoke")
    expert, boot = expert_cache_path(base), bootstrap_dir(base)
    monkeypatch.setattr(cosil, "__version__", "0.0.0-test")
    assert expert_cache_path(base) != expert and bootstrap_dir(base) != boot
