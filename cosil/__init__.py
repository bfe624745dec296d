"""cosil: co-design of robot bodies and behaviour with self-imitation learning (CoSIL)."""

import os
import sys
import warnings
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cosil.runs.export import NumpyPolicy

# Headless machines (no DISPLAY) render offscreen through EGL unless the user chose otherwise;
# MuJoCo reads this when it is first imported.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    if "mujoco" in sys.modules:
        warnings.warn(
            "mujoco was imported before cosil, so it chose its OpenGL backend without a "
            "display and rendering will fail; import cosil first, or set MUJOCO_GL=egl",
            RuntimeWarning,
            stacklevel=2,
        )
    os.environ["MUJOCO_GL"] = "egl"

from cosil import envs as envs  # noqa: E402  (registers the cosil/* Gymnasium environments)

__version__ = "0.6.0"


def load_policy(run: str | os.PathLike[str], design: str | int = "best") -> "NumpyPolicy":
    """The policy a run trained on one of its designs (``best``: highest score, ``last``, or
    a design id), as numpy: ``predict(obs, deterministic=True) -> (action, None)`` as in
    Stable-Baselines3, or call it, ``policy(obs) -> action``; its ``design`` is the design.
    Reads the run's files only (nothing in them is imported or executed)."""
    from cosil.analysis.results import load_run, resolve_design
    from cosil.runs.export import read_policy

    data = load_run(run)
    return read_policy(run, resolve_design(data, design).design_id, data.config)
