"""Design optimisation (Sec. 3.5): PSO, random search and CMA-ES over the Eq. (14) surrogate."""

from cosil.design.base import Objective, Optimiser, OptimiserResult, validate_bounds
from cosil.design.cmaes import CMAES, CMAESConfig
from cosil.design.proposer import DesignProposal, propose_design, uses_random_design
from cosil.design.pso import PSO, PSOConfig
from cosil.design.random_search import RandomSearch, RandomSearchConfig
from cosil.design.registry import OPTIMISERS, make_optimiser
from cosil.design.surrogate import QFn, design_objective, replace_design

__all__ = [
    "CMAES",
    "OPTIMISERS",
    "PSO",
    "CMAESConfig",
    "DesignProposal",
    "Objective",
    "Optimiser",
    "OptimiserResult",
    "PSOConfig",
    "QFn",
    "RandomSearch",
    "RandomSearchConfig",
    "design_objective",
    "make_optimiser",
    "propose_design",
    "replace_design",
    "uses_random_design",
    "validate_bounds",
]
