"""Plain-SAC learning curves (the expert trainer of Sec. 4.1, quick-preset sizes) under the
paper's reward scale (z-score, alpha 0.2) and the authors' (10 (z + 1), alpha 0.05).

    python expert_curve.py curves.jsonl halfcheetah:paper:0:60 halfcheetah:authors:0:60 ...

Each job is ROBOT:SCALE:SEED:EPISODES; one JSON line per job is appended to the output file
(training returns per episode, the returns of 3 deterministic demonstrations, seconds).
``python expert_curve.py --plot curves.jsonl curves.png`` draws the curves.
"""

from __future__ import annotations

import json
import sys
import time

from cosil.coadapt.expert import train_expert
from cosil.coadapt.learner import learner_for, make_env
from cosil.coadapt.presets import make_config


def run(out: str, jobs: list[str]) -> None:
    for job in jobs:
        robot, scale, seed, episodes = job.split(":")
        config = make_config(
            robot, "cosil", "quick", int(seed), expert_episodes=int(episodes), demos=3,
            reward_scale=scale,
        )  # fmt: skip
        start = time.time()
        _demos, info = train_expert(config, learner_for(config), make_env(config), log=print)
        record = {
            "robot": robot, "scale": scale, "seed": int(seed),
            "returns": info["training_returns"], "demo_returns": info["demo_returns"],
            "seconds": time.time() - start,
        }  # fmt: skip
        with open(out, "a") as f:
            f.write(json.dumps(record) + "\n")


def plot(path: str, png: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(path) as f:
        records = [json.loads(line) for line in f]
    robots = sorted({r["robot"] for r in records})
    fig, axes = plt.subplots(1, len(robots), figsize=(5 * len(robots), 3.5), squeeze=False)
    colours = {"paper": "tab:blue", "authors": "tab:red"}
    for ax, robot in zip(axes[0], robots, strict=True):
        for r in (r for r in records if r["robot"] == robot):
            label = f"{r['scale']} seed {r['seed']}"
            alpha = 0.5 + 0.25 * r["seed"]
            ax.plot(r["returns"], color=colours[r["scale"]], alpha=alpha, label=label)
        ax.set(title=f"{robot}: plain SAC (expert)", xlabel="episode", ylabel="return")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)


if __name__ == "__main__":
    if sys.argv[1] == "--plot":
        plot(sys.argv[2], sys.argv[3])
    else:
        run(sys.argv[1], sys.argv[2:])
