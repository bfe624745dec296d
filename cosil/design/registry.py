"""Optimiser registry and factories: ``make_optimiser("pso", n_particles=100)`` and
``optimiser_from_config(PSOConfig(n_particles=100))``."""

from __future__ import annotations

import dataclasses
from typing import Any

from cosil.design.base import Optimiser
from cosil.design.cmaes import CMAES, CMAESConfig
from cosil.design.pso import PSO, PSOConfig
from cosil.design.random_search import RandomSearch, RandomSearchConfig

OPTIMISERS: dict[str, tuple[type, type]] = {
    "pso": (PSO, PSOConfig),
    "random": (RandomSearch, RandomSearchConfig),
    "cmaes": (CMAES, CMAESConfig),
}
"""name -> (optimiser class, config class)."""


def make_optimiser(name: str, **fields: Any) -> Optimiser:
    """Build a registered optimiser from its name and config fields.

    Raises ``ValueError`` for an unknown name, an unknown field, or an invalid field value
    (each config validates itself), naming the field, the value and what is allowed.
    """
    if name not in OPTIMISERS:
        raise ValueError(f"name must be one of {sorted(OPTIMISERS)}, got {name!r}")
    cls, config_cls = OPTIMISERS[name]
    allowed = [f.name for f in dataclasses.fields(config_cls)]
    unknown = sorted(set(fields) - set(allowed))
    if unknown:
        raise ValueError(
            f"unknown field {unknown[0]!r} (value {fields[unknown[0]]!r}) for optimiser "
            f"{name!r}; allowed fields: {allowed}"
        )
    return cls(config_cls(**fields))


def optimiser_from_config(config: PSOConfig | RandomSearchConfig | CMAESConfig) -> Optimiser:
    """The optimiser that ``config`` (an instance of a registered config class) configures."""
    for cls, config_cls in OPTIMISERS.values():
        if type(config) is config_cls:
            return cls(config)
    raise TypeError(f"{type(config).__name__} is no registered optimiser config")
