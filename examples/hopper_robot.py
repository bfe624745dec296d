"""A new co-design robot in one small module: Hopper with adaptable thigh and leg lengths.

This is the extension point of ``cosil.envs``: subclass ``CoDesignEnv``, say which spec
attributes the design changes (as formulas of the design), where the markers are, and what the
reward is; then ``register_robot``. Run ``python examples/hopper_robot.py`` to try it.
"""

from __future__ import annotations

# isort: off
import cosil  # noqa: F401  (first: without a display it picks EGL before MuJoCo loads)

# isort: on
import mujoco
import numpy as np
from numpy.typing import NDArray

from cosil.envs import CoDesignEnv, Marker, register_robot
from cosil.envs.assets import stock_spec
from cosil.envs.base import SpecKey
from cosil.envs.observation import ObsPart
from cosil.envs.start_states import RootHeightShift, root_height_rule


class HopperEnv(CoDesignEnv):
    """Gymnasium's Hopper; design: thigh and leg full lengths (stock .45, .5)."""

    robot = "hopper"
    design_names = ("thigh", "leg")
    stock_design = (0.45, 0.5)
    frame_skip_default = 4
    root_z_qpos = 1

    def __init__(self, *, reset_noise_scale: float = 5e-3, **kwargs) -> None:
        super().__init__(reset_noise_scale=reset_noise_scale, **kwargs)

    def _load_spec(self) -> mujoco.MjSpec:
        spec = stock_spec("hopper.xml")
        spec.body("thigh").add_site(name="hip", pos=[0, 0, 0])
        spec.body("foot").add_site(name="foot", pos=[-0.065, 0, 0.1])
        return spec

    def _geometry(self, design: NDArray[np.float64]) -> dict[SpecKey, NDArray[np.float64]]:
        thigh, leg = design
        return {
            ("geom", "thigh_geom", "pos"): np.array([0, 0, -thigh / 2]),
            ("geom", "thigh_geom", "size"): np.array([0.05, thigh / 2, 0]),
            ("body", "leg", "pos"): np.array([0, 0, -(thigh + leg / 2)]),
            ("joint", "leg_joint", "pos"): np.array([0, 0, leg / 2]),
            ("geom", "leg_geom", "size"): np.array([0.04, leg / 2, 0]),
            ("body", "foot", "pos"): np.array([0.13, 0, -(leg / 2 + 0.1)]),
        }

    def _markers(self) -> list[Marker]:
        return [Marker("foot", "foot", "hip", "leg")]

    def _limb_lengths(self, design: NDArray[np.float64]) -> dict[str, float]:
        return {"leg": float(design.sum())}

    # All but the x position, then the velocities clipped at 10: declared as data, so the
    # environment builds it and `cosil export` writes it into policy.json.
    obs_parts = (ObsPart("qpos", 1), ObsPart("qvel", clip=10.0))

    def _reset_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        n = self._reset_noise_scale
        qpos = self.init_qpos + self.np_random.uniform(-n, n, size=self.model.nq)
        qvel = self.init_qvel + self.np_random.uniform(-n, n, size=self.model.nv)
        return qpos, qvel

    def start_obs_rule(self) -> RootHeightShift:
        """Eq. 14's start states of a candidate design: only the start height (observation 0)
        depends on the design, and the geometry is affine in it."""
        return root_height_rule(self, height_index=0)

    def _reward(
        self, action: NDArray[np.float64], x_before: float
    ) -> tuple[float, dict[str, float], bool]:
        velocity = (self._x_position() - x_before) / self.dt
        ctrl = 1e-3 * float(np.sum(np.square(action)))
        z, angle = self.data.qpos[1:3]
        healthy = z > 0.7 * self.height_scale and abs(angle) < 0.2
        terms = {"reward_forward": velocity, "reward_ctrl": -ctrl, "reward_survive": 1.0}
        return velocity + 1.0 - ctrl, terms, not healthy


register_robot("hopper", "cosil/Hopper-v0", f"{__name__}:HopperEnv", 1000)

if __name__ == "__main__":
    import gymnasium as gym

    env = gym.make("cosil/Hopper-v0")
    obs, info = env.reset(seed=0, options={"design": [0.6, 0.4]})
    for _ in range(100):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    print("design", info["design"], "features", np.round(info["features"], 3))
