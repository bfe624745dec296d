"""Probes of malformed run files and policy files: each is one error line naming the file
and the field, never a traceback."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_probe_readers import error_of, report

from cosil.runs.checkpoint import CheckpointError


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("score", "x", "score = 'x'"),
        ("score", [1], "score = [1]"),
        ("episodes", [1], "episodes = [1]"),
        ("design", [10**400, 0.0], "design = "),
    ],
)
def test_ill_typed_design_records_are_one_error_line(run, tmp_path, capsys, field, value, expected):
    lines = (run / "designs.jsonl").read_text().splitlines()
    record = json.loads(lines[1])
    record[field] = value
    lines[1] = json.dumps(record)
    (run / "designs.jsonl").write_text("\n".join(lines) + "\n")
    err = error_of(capsys, report(run, tmp_path))
    assert "designs.jsonl line 2" in err and expected in err


def test_an_ill_typed_score_top_fraction_is_one_error_line(run, tmp_path, capsys) -> None:
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**config, "score_top_fraction": [1]}))
    err = error_of(capsys, report(run, tmp_path))
    assert "config.json" in err and "score_top_fraction = [1]" in err


def write_policy(run: Path, params: object, hidden: object = (8,), act_dim: object = 6) -> None:
    from cosil.runs.checkpoint import save_tree
    from cosil.runs.policy_io import policy_path

    path = policy_path(run, 0)
    path.parent.mkdir(exist_ok=True)
    tree = {"policy": params, "hidden": list(hidden), "act_dim": act_dim, "design": np.zeros(3)}
    save_tree(path, tree)


def good_params(obs_dim: int, hidden=(8,), act_dim=6) -> dict:
    import jax

    from cosil.agents.networks import GaussianPolicy

    params = GaussianPolicy(hidden, act_dim).init(jax.random.key(0), np.zeros(obs_dim, "f4"))
    return jax.tree_util.tree_map(np.asarray, params)


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"params": {}},
        "x",
        {"params": {"MLP_0": {"Dense_0": {"kernel": np.zeros((3, 8), "f4")}}}},
    ],
    ids=["empty", "empty-params", "a-string", "a-layer-short"],
)
def test_video_on_policy_files_with_bad_parameters_is_one_error_line(run, tmp_path, capsys, params):
    write_policy(run, params)
    out = tmp_path / "v.mp4"
    err = error_of(capsys, ["video", str(run), "--design", "0", "--out", str(out)])
    assert "design-0000.cosil" in err and "policy" in err
    assert not out.exists()


def test_a_policy_of_the_wrong_shape_or_dtype_is_refused(tmp_path, hostile_writer) -> None:
    from cosil.runs.policy_io import load_policy

    write_policy(tmp_path, good_params(5))
    load_policy(tmp_path, 0)  # the network's own parameters load
    bad = good_params(5)
    bad["params"]["MLP_0"]["Dense_1"]["bias"] = np.zeros(5, "f4")  # 2 * act_dim = 12 outputs
    write_policy(tmp_path, bad)
    with pytest.raises(ValueError, match="not those of a policy network"):
        load_policy(tmp_path, 0)
    bad = good_params(5)  # a numeric dtype the decoder allows, but not the network's float32
    bad["params"]["MLP_0"]["Dense_0"]["kernel"] = np.zeros((5, 8), "f8")
    write_policy(tmp_path, bad)
    with pytest.raises(ValueError, match="not those of a policy network"):
        load_policy(tmp_path, 0)
    bad["params"]["MLP_0"]["Dense_0"]["kernel"] = np.zeros((5, 8), "<U2")  # not even numeric
    write_policy(tmp_path, bad)
    with pytest.raises(CheckpointError, match=r"design-0000\.cosil"):
        load_policy(tmp_path, 0)
    write_policy(tmp_path, good_params(5), hidden=(10**9,))
    with pytest.raises(ValueError, match="hidden = "):
        load_policy(tmp_path, 0)


@pytest.mark.parametrize(
    ("manifest", "expected"),
    [
        ("[]", "holds a list"),
        ("{}", "'invocations'"),
        ('{"invocations": [], "runs": {}}', "prepare"),
    ],
)
def test_sweep_on_a_malformed_sweep_json_is_one_error_line(tmp_path, capsys, manifest, expected):
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "sweep.json").write_text(manifest)
    argv = ["sweep", "--robots", "halfcheetah", "--methods", "coadapt", "--seeds", "0"]
    err = error_of(capsys, [*argv, "--preset", "smoke", "--out", str(out), "--dry-run"])
    assert "sweep.json" in err and expected in err
