"""cosil: co-design of robot bodies and behaviour with self-imitation learning (CoSIL)."""

import os
import sys
import warnings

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

__version__ = "0.5.0"
