"""Run a design and policy that ``cosil export`` wrote, with numpy alone (no JAX, Flax, Optax).

    cosil export runs/quick-halfcheetah --design best --out exported/
    python examples/run_exported.py exported/ --episodes 3

It reads ``policy.npz`` and ``policy.json`` (the layers, their activations, how the output
becomes an action), makes the robot's environment at the exported design with
``gymnasium.make`` and prints each episode's return. A robot of your own needs its module:
``--robot-module examples/hopper_robot.py``. ``robot.xml`` is the same model for any MuJoCo
program: ``mujoco.MjModel.from_xml_path("exported/robot.xml")``, start state in keyframe
``start``; each environment step is ``frame_skip`` (``design.json``) physics steps.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

# isort: off
import cosil  # first: registers the cosil/* environments (and picks EGL without a display)

# isort: on
import gymnasium as gym
import numpy as np


def load_policy(folder: Path):
    """The exported policy as a function: observation -> action in [-1, 1]."""
    spec = json.loads((folder / "policy.json").read_text())
    if spec.get("format") != "cosil-policy-1":
        raise SystemExit(
            f"{folder}/policy.json: format {spec.get('format')!r} is not cosil-policy-1"
        )
    with np.load(folder / spec["weights"], allow_pickle=False) as weights:
        layers = [
            (weights[layer["kernel"]], weights[layer["bias"]], layer["activation"])
            for layer in spec["layers"]
        ]
    low, high = spec["output"]["mean"]

    def policy(obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, np.float32)
        for kernel, bias, activation in layers:
            x = x @ kernel + bias
            if activation == "relu":
                x = np.maximum(x, 0.0)
        return np.tanh(x[..., low:high])  # the deterministic action: tanh of the mean

    return policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="the folder cosil export wrote")
    parser.add_argument("--episodes", type=int, default=1, help="episodes to run (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first reset")
    parser.add_argument("--robot-module", default=None, help="module of a robot of your own")
    args = parser.parse_args()
    if args.robot_module:
        cosil.envs.import_robot_modules([args.robot_module])
    info = json.loads((args.folder / "design.json").read_text())
    policy = load_policy(args.folder)
    env = gym.make(
        info["env_id"], max_episode_steps=info["max_episode_steps"], **info["env_kwargs"]
    )
    for episode in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + episode, options={"design": info["design"]})
        total, steps, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total, steps, done = total + float(reward), steps + 1, terminated or truncated
        print(f"episode {episode}: return {total:.2f} ({steps} steps)")
    env.close()


if __name__ == "__main__":
    main()
