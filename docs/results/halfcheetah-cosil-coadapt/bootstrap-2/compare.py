"""Optimised designs after 2 against 5 bootstrap designs (Co-Adaptation, seeds 0-1): score,
unit-box distance to the nearest bootstrap design, share of parameters outside the bootstrap
designs' range, share on a bound.

    python compare.py STUDY_DIR B2_DIR
"""

import json
import sys

import numpy as np

import cosil.envs


def summary(path: str) -> list[tuple]:
    env = cosil.envs.make("halfcheetah").unwrapped
    low, high = env.design_space.low, env.design_space.high
    with open(f"{path}/designs.jsonl") as f:
        designs = [json.loads(line) for line in f]
    boot = (np.array([d["design"] for d in designs if d["phase"] == "bootstrap"]) - low) / (
        high - low
    )
    rows = []
    for d in (d for d in designs if d["phase"] == "optimised"):
        u = (np.array(d["design"]) - low) / (high - low)
        outside = ((u < boot.min(0) - 1e-6) | (u > boot.max(0) + 1e-6)).mean()
        on_bound = ((u <= 1e-6) | (u >= 1 - 1e-6)).mean()
        nearest = np.min(np.linalg.norm(boot - u, axis=1))
        rows.append(
            (
                d["design_id"],
                round(d["score"]),
                round(float(nearest), 3),
                float(outside),
                float(on_bound),
            )
        )
    return rows


if __name__ == "__main__":
    study, b2 = sys.argv[1], sys.argv[2]
    for seed in (0, 1):
        print("5 bootstrap, seed", seed, summary(f"{study}/halfcheetah-coadapt-seed{seed}"))
        print("2 bootstrap, seed", seed, summary(f"{b2}/halfcheetah-coadapt-seed{seed}"))
