"""Probes of the shared cache: an expert entry whose arrays are intact but of the wrong width,
not finite, or not numbers, and a bootstrap entry whose checkpoints hold a wrong tree, are set
aside (``*.bad-*``) and rebuilt, never handed to a run."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from cosil.coadapt.learner import make_env
from cosil.coadapt.presets import make_config
from cosil.imitation import Demonstrations
from cosil.runs import cache
from cosil.runs.atomic import atomic_write_bytes
from cosil.runs.checkpoint import load_tree, read_meta, save_tree
from cosil.runs.lifecycle import prepare_bootstrap


def plant(path, features, returns, info) -> None:
    buf = io.BytesIO()
    np.savez(buf, features=features, lengths=np.array([len(features)]), returns=returns,
             info=json.dumps(info))  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, buf.getvalue())


@pytest.mark.parametrize("damage", ["width", "nan", "strings", "returns-nan"])
def test_an_expert_entry_with_bad_features_is_set_aside_and_rebuilt(tmp_path, monkeypatch, damage):
    config = make_config("halfcheetah", "cosil", "smoke", cache_dir=str(tmp_path / "c"))
    width = make_env(config).feature_dim
    path = cache.expert_cache_path(config)
    features, returns = np.zeros((4, width)), np.zeros(1)
    if damage == "width":
        features = np.zeros((4, width + 1))
    elif damage == "nan":
        features[2, 0] = np.nan
    elif damage == "strings":
        features = np.full((4, width), "ab")
    else:
        returns = np.array([np.nan])
    plant(path, features, returns, {"key": cache.key_values(config, "expert")})
    rebuilt = Demonstrations([np.ones((3, width))], [1.0])
    trained = []

    def train_expert(*_args, **_kwargs):
        trained.append(1)
        return rebuilt, {"demo_returns": [1.0], "training_returns": [1.0]}

    monkeypatch.setattr(cache, "train_expert", train_expert)
    with pytest.warns(RuntimeWarning, match="finite real numbers"):
        demos, info = cache.cached_expert(config, log=lambda _m: None)
    assert trained == [1] and not info["cached"]
    np.testing.assert_array_equal(demos.episodes[0], rebuilt.episodes[0])
    assert list(path.parent.glob(f"{path.name}.bad-*"))  # kept aside, not deleted


def test_a_bootstrap_whose_checkpoints_hold_a_wrong_tree_is_set_aside_and_rebuilt(tmp_path):
    config = make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(tmp_path / "c"))
    path = prepare_bootstrap(config)[0]
    *older, newest = sorted((path / "checkpoints").glob("ckpt-*.cosil"))
    state, meta = load_tree(newest, with_meta=True)
    save_tree(newest, {**state, "population": []}, meta=meta)  # valid digests, wrong trees
    for ckpt in older:
        save_tree(ckpt, {}, meta=read_meta(ckpt))
    with pytest.warns(RuntimeWarning, match="not usable"):
        again, checkpoint = prepare_bootstrap(config)
    assert again == path and checkpoint.state["progress"]["done"]
    assert list(path.parent.glob(f"{path.name}.bad-*"))  # kept aside, not deleted
