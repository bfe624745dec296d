"""cosil's Python entry points above the command line's layers: ``cosil.load_policy``.

``import cosil`` reaches this module only on first use of one of its names (see
``cosil.__getattr__``), so the lower layers, which import ``cosil`` for its environments, never
depend on the analysis layer it reads runs with.
"""

from __future__ import annotations

import os

from cosil.analysis.results import load_run, resolve_design
from cosil.runs.export import NumpyPolicy, read_policy

__all__ = ["load_policy"]


def load_policy(run: str | os.PathLike[str], design: str | int = "best") -> NumpyPolicy:
    """The policy a run trained on one of its designs (``best``: highest score, ``last``, or
    a design id), as numpy: ``predict(obs, deterministic=True) -> (action, None)`` as in
    Stable-Baselines3, or call it, ``policy(obs) -> action``; its ``design`` is the design.
    Reads the run's files only (nothing in them is imported or executed)."""
    data = load_run(run)
    return read_policy(run, resolve_design(data, design).design_id, data.config)
