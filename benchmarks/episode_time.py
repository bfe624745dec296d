"""Seconds per 1000-step HalfCheetah training episode (paper sizes, one update a step, the
policy acting) for each method named, as the co-design loop runs it: the minimum of
``--episodes`` after a warm-up episode. Meant for paired runs of two checkouts (see
``paired_episodes.sh``), so it uses only the loop's public surface. Prints one JSON line:
``{"coadapt": 6.1, "cosil": 12.5, "device": ...}``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from cosil.coadapt.loop import CoDesignRun, Hooks
from cosil.coadapt.presets import make_config
from cosil.imitation import Demonstrations


def episode_seconds(method: str, episodes: int) -> float:
    config = make_config(
        "halfcheetah", method, "paper", bootstrap_designs=0, designs=1, random_steps=0,
        buffer_capacity=200_000,
    )  # fmt: skip
    run = CoDesignRun(config, Hooks(log=lambda _m: None))
    if run.learner.use_il:  # stand-in demonstrations: the cost does not depend on them
        rng = np.random.default_rng(0)
        shape = (config.schedule.max_episode_steps + 1, run.feat_dim)
        run.D = Demonstrations([rng.normal(size=shape) for _ in range(10)], list(range(10)))
    run._episode()  # warm-up: compiles, fills C past a batch
    times = []
    for _ in range(episodes):
        start = time.perf_counter()
        run._episode()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("methods", nargs="*", default=["coadapt", "cosil"])
    parser.add_argument("--episodes", type=int, default=2)
    args = parser.parse_args()
    from peak import device_info

    out = {m: round(episode_seconds(m, args.episodes), 3) for m in args.methods}
    print(json.dumps(out | device_info()))


if __name__ == "__main__":
    main()
