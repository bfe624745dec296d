"""Shared bootstrap designs: computed once, adopted by every method, bit for bit the same."""

from __future__ import annotations

import json

from test_session import assert_same_results

from cosil.coadapt.presets import make_config
from cosil.experiment.session import train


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
