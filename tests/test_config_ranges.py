"""One declaration per field: its range (metadata) is checked by the component and, by flat name
(the flag's name), by the co-design config; a field without a range or a declared dependence is
refused; the optimiser names come from the registry."""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cosil.cli import main
from cosil.coadapt import fields
from cosil.coadapt.config import CoDesignConfig, DesignConfig
from cosil.coadapt.presets import make_config
from cosil.design.registry import OPTIMISERS, optimiser_from_config
from cosil.ranges import AT_LEAST_1, Range, check_fields


def outside(declared: Range, integer: bool) -> typing.Any:
    """A value just outside ``declared``."""
    if declared.items:
        return ()
    if declared.low is not None:
        return declared.low if declared.low_open else declared.low - 1
    if declared.high is not None:
        return declared.high if declared.high_open else declared.high + 1
    assert not integer
    return math.nan


def ranged_leaves() -> list[fields.Leaf]:
    return [leaf for leaf in fields.leaves(CoDesignConfig) if leaf.range is not None]


def is_integer(leaf: fields.Leaf) -> bool:
    base = fields.optional_base(leaf.kind)
    return int in (base, *typing.get_args(base))


def group_of(leaf: fields.Leaf) -> tuple[type, str]:
    """The config class holding ``leaf`` and the field's own name there."""
    cls: type = CoDesignConfig
    for attr in leaf.path[:-1]:
        cls = typing.get_type_hints(cls)[attr]
    return cls, leaf.path[-1]


@pytest.mark.parametrize("leaf", ranged_leaves(), ids=lambda leaf: leaf.name)
def test_one_range_declaration_is_checked_by_the_config_and_the_component(leaf) -> None:
    bad = outside(leaf.range, is_integer(leaf))
    with pytest.raises(ValueError, match=rf"^{leaf.name} = .* is not allowed; "):
        make_config("walker", "cosil", "smoke", **{leaf.name: bad})
    cls, name = group_of(leaf)
    if cls is not CoDesignConfig and "__post_init__" in vars(cls):  # a component: checks itself
        with pytest.raises(ValueError, match=rf"^{cls.__name__}\.{name} = .* is not allowed; "):
            cls(**{name: bad})


def test_every_numeric_leaf_declares_a_range() -> None:
    numeric = {leaf.name for leaf in fields.leaves(CoDesignConfig) if fields.is_numeric(leaf.kind)}
    assert len(numeric) > 50 and {leaf.name for leaf in ranged_leaves()} == numeric


def test_a_field_declared_without_a_range_or_a_dependence_is_refused() -> None:
    @dataclass(frozen=True)
    class NoRange:
        n: int = field(default=1, metadata={"help": "a count", "expert": True, "bootstrap": True})

    with pytest.raises(TypeError, match="NoRange.n declares no range"):
        fields.leaves(NoRange)

    @dataclass(frozen=True)
    class NoDependence:
        n: int = field(default=1, metadata={"help": "a count", "range": AT_LEAST_1})

    with pytest.raises(TypeError, match="config field n does not declare whether expert"):
        fields.dependent(NoDependence, "expert")
    for kind in ("expert", "bootstrap"):  # the real config declares every leaf
        assert fields.dependent(CoDesignConfig, kind)


def test_cli_error_names_the_flag_not_the_component_field(capsys) -> None:
    for flag, name in [
        ("--random-samples", "random_samples"),
        ("--pso-particles", "pso_particles"),
    ]:
        assert main(["train", "walker", flag, "0", "--print-config"]) == 2
        err = capsys.readouterr().err
        assert err == f"cosil: error: {name} = 0 is not allowed; it must be >= 1\n"


def test_component_checks_the_declared_type_too() -> None:
    @dataclass(frozen=True)
    class Sizes:
        n: int = field(default=1, metadata={"range": AT_LEAST_1})
        x: float | None = field(default=None, metadata={"range": Range(low=0, none="off")})

    check_fields(Sizes(n=3, x=0.5))
    check_fields(Sizes(n=3, x=None))
    for bad in [{"n": 2.5}, {"n": True}, {"n": 0}, {"x": -1.0}, {"x": math.inf}]:
        with pytest.raises(ValueError, match=r"^Sizes\.[nx] = "):
            check_fields(Sizes(**bad))


def test_optimiser_names_come_from_the_registry_and_name_their_groups() -> None:
    (leaf,) = [leaf for leaf in fields.leaves(CoDesignConfig) if leaf.name == "optimiser"]
    assert leaf.choices == tuple(OPTIMISERS)
    groups = {
        f.name: typing.get_type_hints(DesignConfig)[f.name]
        for f in dataclasses.fields(DesignConfig)
        if dataclasses.is_dataclass(typing.get_type_hints(DesignConfig)[f.name])
    }
    assert groups == {name: config_cls for name, (_, config_cls) in OPTIMISERS.items()}
    for name, (_, config_cls) in OPTIMISERS.items():
        assert type(make_config("walker", optimiser=name).design.chosen) is config_cls


def neg_sphere(x):
    return -jnp.sum(x**2, axis=1)


@pytest.mark.parametrize("name", sorted(OPTIMISERS))
def test_the_smoke_preset_keeps_every_registered_optimiser_small(name) -> None:
    """A new optimiser's sizes must be shrunk by ``SIZE_PRESETS`` (cosil/coadapt/presets.py) too:
    the smoke runs of the tests evaluate a few hundred designs a design step, not 175 000."""
    config = make_config("walker", "coadapt", "smoke", optimiser=name).design.chosen
    optimiser = optimiser_from_config(config)
    result = optimiser.optimise(neg_sphere, -np.ones(4), np.ones(4), jax.random.key(0))
    assert 0 < result.evaluations <= 256, f"smoke preset leaves {name} at {config}"
