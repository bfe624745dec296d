"""cosil: co-design of robot bodies and behaviour with self-imitation learning (CoSIL)."""

import importlib
import os
import sys
import warnings
from typing import Any

# A child Python that a library cosil loads starts (glfw checks its library with
# ``python -c``) would put the working directory first on sys.path, so a ctypes.py planted in a
# colleague's run folder would run. Since 3.11, PYTHONSAFEPATH leaves it off in every child.
os.environ.setdefault("PYTHONSAFEPATH", "1")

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


def __getattr__(name: str) -> Any:
    # cosil.load_policy, imported on first use: by name, so that the layers below, which
    # import cosil for its environments, never depend on the layers above (lint-imports).
    if name == "load_policy":
        return importlib.import_module("cosil.api").load_policy
    raise AttributeError(f"module 'cosil' has no attribute {name!r}")
