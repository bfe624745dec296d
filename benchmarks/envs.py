"""Environment speed: env steps/s with random actions and ms per set_design + reset.

Prints one JSON object on its last line:
``{"robots": {"halfcheetah": {"steps_per_s": ..., "set_design_ms": ...}, ...}}``.
Each figure is the median of several repeats.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np
from peak import device_info

import cosil
from cosil.envs import ROBOTS


def steps_per_second(env, steps: int, rng: np.random.Generator) -> float:
    actions = rng.uniform(-1, 1, (steps, *env.action_space.shape))
    env.reset(seed=0)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, _, _ = env.step(action)
        if terminated:
            env.reset()
    return steps / (time.perf_counter() - start)


def set_design_ms(env, repeats: int, rng: np.random.Generator) -> float:
    times = []
    for _ in range(repeats):
        design = rng.uniform(env.design_space.low, env.design_space.high)
        start = time.perf_counter()
        env.set_design(design)
        env.reset()
        times.append(time.perf_counter() - start)
    return 1000 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--robots", nargs="*", default=sorted(ROBOTS))
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    rng = np.random.default_rng(0)
    out = {}
    for robot in args.robots:
        env = cosil.envs.make(robot).unwrapped
        rates = [steps_per_second(env, args.steps, rng) for _ in range(args.repeats)]
        out[robot] = {
            "steps_per_s": round(float(np.median(rates)), 1),
            "set_design_ms": round(set_design_ms(env, 10 * args.repeats, rng), 3),
        }
        print(robot, out[robot], flush=True)
    print(json.dumps({"robots": out} | device_info()))


if __name__ == "__main__":
    main()
