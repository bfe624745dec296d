"""cosil's Python entry points above the command line's layers: ``cosil.load_policy``.

``import cosil`` reaches this module only on first use of one of its names (see
``cosil.__getattr__``), so the lower layers, which import ``cosil`` for its environments, never
depend on the analysis layer it reads runs with.
"""

from __future__ import annotations

import os
from pathlib import Path

from cosil.analysis.results import load_run, resolve_design
from cosil.runs.export import EXPORT_FILES, NumpyPolicy, check_design, run_policy

__all__ = ["load_policy"]


def load_policy(run: str | os.PathLike[str], design: str | int = "best") -> NumpyPolicy:
    """The policy a run trained on one of its designs (``best``: highest score, ``last``, or
    a design id), as numpy: ``predict(obs, deterministic=True) -> (action, None)`` as in
    Stable-Baselines3, or call it, ``policy(obs) -> action``; its ``design`` is the design.
    Reads the run's files only (nothing in them is imported or executed), and checks the
    policy against the run's robot and the design it records, as ``cosil export`` does."""
    which = check_design(design, "design =")  # 1.5 or True is no design id
    path = Path(run)
    if not path.is_dir():
        what = "is not a folder" if os.path.lexists(path) else "does not exist"
        raise ValueError(f"{path} {what}; allowed: a run directory")
    if not os.path.lexists(path / "config.json") and os.path.lexists(path / "policy.json"):
        raise ValueError(
            f"{path} is an export ({', '.join(EXPORT_FILES)}), not a run directory: "
            "cosil.load_policy reads a run; examples/run_exported.py runs an export"
        )
    data = load_run(path)
    record = resolve_design(data, which)
    return run_policy(path, record.design_id, record.design, data.config)[1]
