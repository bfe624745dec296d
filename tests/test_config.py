"""The co-design config: nested components, one flat name per leaf, flags generated from it."""

from __future__ import annotations

import argparse
import json
import re

import pytest

from cosil.agents import NormalizerConfig
from cosil.cli.flags import config_flags, config_overrides
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.fields import is_nested_tuple, leaves
from cosil.coadapt.learner import learner_for
from cosil.coadapt.presets import METHOD_PRESETS, ROBOT_PRESETS, SIZE_PRESETS, make_config
from cosil.design import CMAESConfig, PSOConfig
from cosil.design.cmaes import CMAES
from cosil.design.registry import optimiser_from_config


def parse(*argv: str) -> dict:
    parser = argparse.ArgumentParser()
    config_flags(parser)
    return config_overrides(parser.parse_args(list(argv)))


def test_flat_names_reach_the_nested_component_configs():
    c = make_config(
        "walker", "cosil", "smoke", pso_particles=33, pso_boundary="periodic", sail_gp_lambda=5.0,
        lr=1e-3, episodes_per_design=4, grad_clip_norm=10.0, reward_norm_scale=10.0,
    )  # fmt: skip
    assert c.design.pso == PSOConfig(n_particles=33, iterations=4, boundary="periodic")
    assert (c.sail.gp_lambda, c.sac.lr, c.sac.grad_clip_norm) == (5.0, 1e-3, 10.0)
    assert c.schedule.episodes_per_design == 4
    # Both reward streams are normalised alike, as reward_norm says.
    assert c.sac.rl_norm == c.sac.il_norm == c.reward_norm == NormalizerConfig(scale=10.0)
    learner = learner_for(c)
    assert learner.sac == c.sac and learner.sail.gp_lambda == 5.0 and learner.sail.design_dim > 0


def test_chosen_optimiser_gets_its_own_settings():
    c = make_config("walker", "coadapt", "smoke", optimiser="cmaes", cmaes_iterations=7)
    assert c.design.chosen == CMAESConfig(iterations=7)
    optimiser = optimiser_from_config(c.design.chosen)
    assert isinstance(optimiser, CMAES) and optimiser.config.iterations == 7
    # As before the split, CMA-ES runs as many generations as PSO iterations by default.
    assert (
        make_config("walker").design.cmaes.iterations == make_config("walker").design.pso.iterations
    )


def test_to_dict_is_flat_json_and_from_dict_reads_it_back():
    c = make_config("humanoid", "coil", "quick", hidden_sizes=(64, 64, 64), target_entropy=-3.0)
    flat = c.to_dict()
    assert list(flat) == [leaf.name for leaf in leaves(CoDesignConfig)]
    assert all(not isinstance(v, dict) for v in flat.values())
    assert "design_dim" not in flat and "sail_design_dim" not in flat  # from the env
    assert not any(name.startswith(("rl_norm", "il_norm")) for name in flat)  # = reward_norm
    assert CoDesignConfig.from_dict(json.loads(json.dumps(flat))) == c


def test_from_dict_names_unknown_fields_and_lists_the_allowed():
    with pytest.raises(ValueError, match=r"unknown config fields \['hidden', 'nope'\]") as e:
        CoDesignConfig.from_dict({"robot": "walker", "hidden": [8], "nope": 1})
    assert "'pso_velocity_init'" in str(e.value) and "'hidden_sizes'" in str(e.value)
    with pytest.raises(ValueError, match=r"\['omga'\] \('omga': did you mean 'omega'\?\)"):
        CoDesignConfig.from_dict({"robot": "walker", "omga": 0.1})  # a typo gets a suggestion


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("lr", 0.0, "lr = 0.0 is not allowed; it must be > 0"),
        ("sail_gp_lambda", -1.0, "sail_gp_lambda = -1.0 is not allowed; it must be >= 0"),
        ("pso_boundary", "wrap", r"pso_boundary = 'wrap' is not allowed; choose one of \['clip'"),
        ("pso_velocity_init", -0.1, "pso_velocity_init = -0.1 is not allowed"),
        ("cmaes_population", 1, "cmaes_population = 1 is not allowed; it must be >= 2"),
        ("grad_clip_norm", 0.0, r"grad_clip_norm = 0.0 is not allowed; it must be > 0 \(none"),
        ("sail_betas", (0.5, 1.0), "sail_betas = \\(0.5, 1.0\\) is not allowed"),
        ("hidden_sizes", (), r"hidden_sizes = \(\) is not allowed; it must be one or more layer"),
        ("batch_size", 2.5, "batch_size = 2.5 is not allowed; it must be of type int"),
        ("tau", 2.0, r"tau = 2.0 is not allowed; it must be in \(0, 1\]"),
    ],
)
def test_bad_values_name_the_flat_field_the_value_and_what_is_allowed(field, value, message):
    with pytest.raises(ValueError, match=message):
        make_config("walker", "cosil", "smoke", **{field: value})
    with pytest.raises(ValueError, match=message):
        make_config("walker", "cosil", "smoke").replace(**{field: value})


def test_presets_use_flat_names_and_give_valid_configs():
    names = {leaf.name for leaf in leaves(CoDesignConfig)}
    for table in (ROBOT_PRESETS, METHOD_PRESETS, SIZE_PRESETS):
        for values in table.values():
            assert set(values) <= names
    for robot in ROBOT_PRESETS:
        for method in METHOD_PRESETS:
            assert make_config(robot, method, "smoke").method == method


def test_every_leaf_is_one_documented_flag():
    parser = argparse.ArgumentParser()
    config_flags(parser)
    options = parser.format_help().split("config fields")[1]
    described = re.findall(r"^  (--[a-z0-9-]+)", options, re.MULTILINE)
    own = ("robot", "method", "seed", "preset")
    # a sequence of designs comes from a file: train's own --design-sequence FILE
    named = [
        leaf
        for leaf in leaves(CoDesignConfig)
        if leaf.name not in own and not is_nested_tuple(leaf.kind)
    ]
    assert [leaf.name for leaf in leaves(CoDesignConfig) if is_nested_tuple(leaf.kind)] == [
        "design_sequence"
    ]
    assert described == ["--" + leaf.name.replace("_", "-") for leaf in named]
    words = " ".join(options.split())
    for leaf in named:
        assert " ".join(leaf.help.split()) in words, leaf.name


def test_flags_parse_every_kind_and_leave_unset_fields_alone():
    assert parse() == {}
    assert parse(
        "--pso-boundary", "periodic", "--grad-clip-norm", "none", "--no-update-demos",
        "--hidden-sizes", "64", "64", "--sail-betas", "0.4", "0.8", "--cmaes-population", "none",
        "--pso-particles", "9", "--omega", "0.3",
    ) == {
        "pso_boundary": "periodic", "grad_clip_norm": None, "update_demos": False,
        "hidden_sizes": [64, 64], "sail_betas": [0.4, 0.8], "cmaes_population": None,
        "pso_particles": 9, "omega": 0.3,
    }  # fmt: skip
    # "none" resets a preset's value, and the overrides make a config.
    c = make_config("walker", "cosil", "smoke", grad_clip_norm=10.0)
    c = c.replace(**parse("--grad-clip-norm", "none", "--sail-betas", "0.4", "0.8"))
    assert c.sac.grad_clip_norm is None and c.sail.betas == (0.4, 0.8)
    with pytest.raises(SystemExit):
        parse("--pso-boundary", "wrap")


def test_omega_opt_follows_an_overridden_omega_unless_given() -> None:
    from cosil.coadapt.presets import make_config

    assert make_config("walker", "cosil").design.omega_opt == 0.2  # the robot's default
    followed = make_config("walker", "cosil", omega=0.35)
    assert (followed.sac.omega, followed.design.omega_opt) == (0.35, 0.35)
    both = make_config("walker", "cosil", omega=0.35, omega_opt=0.05)
    assert (both.sac.omega, both.design.omega_opt) == (0.35, 0.05)
    alone = make_config("walker", "cosil", omega_opt=0.05)
    assert (alone.sac.omega, alone.design.omega_opt) == (0.2, 0.05)


def test_reward_scale_preset_sets_alpha_and_the_normaliser_and_yields_to_given_fields() -> None:
    paper = make_config("walker", "cosil", "smoke")
    assert paper.reward_scale == "paper"
    assert (paper.sac.alpha, paper.reward_norm.scale, paper.reward_norm.shift) == (0.2, 1.0, 0.0)
    authors = make_config("walker", "cosil", "smoke", **parse("--reward-scale", "authors"))
    assert authors.reward_scale == "authors"
    assert (authors.sac.alpha, authors.reward_norm.scale, authors.reward_norm.shift) == (
        0.05, 10.0, 1.0,
    )  # fmt: skip
    # both streams get the normaliser (Sec. 3.4)
    assert authors.sac.rl_norm == authors.sac.il_norm == authors.reward_norm
    # a field given beside the preset wins; the preset's name is kept in config.json
    mixed = make_config("walker", "cosil", reward_scale="authors", alpha=0.1)
    assert (mixed.sac.alpha, mixed.reward_norm.scale) == (0.1, 10.0)
    assert CoDesignConfig.from_dict(json.loads(json.dumps(mixed.to_dict()))) == mixed
    with pytest.raises(ValueError, match="reward_scale = 'huge' is not allowed"):
        make_config("walker", "cosil", reward_scale="huge")
