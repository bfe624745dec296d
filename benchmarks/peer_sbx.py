"""Speed of a peer: SBX (JAX Stable-Baselines) SAC on stock HalfCheetah-v5, on this machine.

`benchmarks/sac_parity.py` reports cosil's env steps/s while learning; the figure that counts is
the ratio to SBX, since an absolute SBX figure taken elsewhere (154 env steps/s, read on a
machine with about 5x this one's matmul peak) does not transfer. This script measures SBX here,
with the same protocol (one gradient step per env step, batch 256, 2 x 256 networks), and the
matmul peak in the same run, so the ratio is apples to apples. SBX is not a cosil dependency;
run it from its own environment:

    python -m venv /tmp/sbxenv && /tmp/sbxenv/bin/pip install torch sbx-rl "gymnasium[mujoco]"
    /tmp/sbxenv/bin/python benchmarks/peer_sbx.py --steps 20000

The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
from peak import device_info, matmul_peak


def main() -> None:
    from sbx import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--warmup", type=int, default=5000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    if args.steps < args.warmup + 2000:
        p.error(f"--steps {args.steps} must be >= --warmup + 2000 ({args.warmup + 2000})")

    class Clock(BaseCallback):
        """Timestamps step warmup + 1000 (compilation done) and the last step."""

        def __init__(self) -> None:
            super().__init__()
            self.marks: dict[int, float] = {}

        def _on_step(self) -> bool:
            if self.num_timesteps in (args.warmup + 1000, args.steps):
                self.marks[self.num_timesteps] = time.perf_counter()
            return True

    peak = matmul_peak()
    model = SAC(
        "MlpPolicy",
        gym.make("HalfCheetah-v5"),
        learning_starts=args.warmup,
        batch_size=256,
        train_freq=1,
        gradient_steps=1,
        seed=args.seed,
        verbose=0,
    )
    clock = Clock()
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=clock)
    wall = time.perf_counter() - t0
    # From 1000 steps after learning starts (compilation excluded), as sac_parity.py's steady rate.
    start, end = args.warmup + 1000, args.steps
    rate = (end - start) / (clock.marks[end] - clock.marks[start])
    print(
        json.dumps(
            {
                "peer": "sbx",
                "env": "HalfCheetah-v5",
                "steps": args.steps,
                "warmup": args.warmup,
                "env_steps_per_s_steady": round(rate, 1),
                "wall_s": round(wall, 1),
                "peak_gflops": round(peak, 1),
                **device_info(),
                "load_avg_1m": os.getloadavg()[0],
            }
        )
    )


if __name__ == "__main__":
    main()
