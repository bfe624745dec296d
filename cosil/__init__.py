"""cosil: co-design of robot bodies and behaviour with self-imitation learning (CoSIL)."""

import contextlib
import importlib
import os
import sys
import warnings
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def _children_off_the_working_folder() -> Iterator[None]:
    """PYTHONSAFEPATH set while cosil loads glfw (Gymnasium's MuJoCo renderer uses it): glfw
    checks its library by running ``python -c``, which would put the working directory first
    on its path, so a ctypes.py planted in a colleague's run folder would run. Only for that:
    set for good, the variable would also take a script's own folder off the path of every
    Python that a program importing cosil starts."""
    before = os.environ.get("PYTHONSAFEPATH")
    os.environ["PYTHONSAFEPATH"] = "1"
    try:
        yield
    finally:
        if before is None:
            del os.environ["PYTHONSAFEPATH"]
        else:
            os.environ["PYTHONSAFEPATH"] = before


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

with _children_off_the_working_folder():
    # now, not when an environment is first made (Gymnasium imports it then); without GLFW
    # here, Gymnasium's own import says so, as before
    with contextlib.suppress(Exception):
        import glfw  # noqa: F401
    from cosil import envs as envs  # noqa: E402  (registers the cosil/* Gymnasium environments)

__version__ = "0.7.0"


def __getattr__(name: str) -> Any:
    # cosil.load_policy, imported on first use: by name, so that the layers below, which
    # import cosil for its environments, never depend on the layers above (lint-imports).
    if name == "load_policy":
        return importlib.import_module("cosil.api").load_policy
    raise AttributeError(f"module 'cosil' has no attribute {name!r}")
