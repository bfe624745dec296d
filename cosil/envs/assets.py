"""Locating Gymnasium's stock MuJoCo assets, which the robots edit with MjSpec."""

from __future__ import annotations

import os

import mujoco
from gymnasium.envs.mujoco import mujoco_env

ASSET_DIR = os.path.join(os.path.dirname(mujoco_env.__file__), "assets")


def stock_spec(filename: str) -> mujoco.MjSpec:
    """Gymnasium's stock model ``filename`` parsed into an editable spec."""
    return mujoco.MjSpec.from_file(os.path.join(ASSET_DIR, filename))
