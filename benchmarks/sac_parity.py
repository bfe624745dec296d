"""Plain SAC (omega = 0) on stock Gymnasium HalfCheetah-v5: learning parity and speed.

Prints the deterministic test return every --eval-every env steps, then one JSON line.
One update per env step on average: after each block of K env steps, K updates run in one
compiled call (batches sampled from the buffer as it is at that point).

Defaults follow the reference figure's protocol (Tianshou's ``examples/mujoco/mujoco_sac.py``:
lr 1e-3 for actor and critics, alpha 0.2 fixed, 10k uniformly random start steps, 2 x 256
networks, batch 256, 10 test episodes); the co-design presets use the paper's lr 3e-4.
Compare speed with ``benchmarks/peer_sbx.py`` run on the same machine.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
import jax
import numpy as np
from peak import device_info, matmul_peak

from cosil.agents.normalizer import NormalizerConfig
from cosil.agents.replay import ReplayBuffer, as_generator
from cosil.agents.sac import SACConfig, act, init_sac, sac_update_many


def evaluate(env: gym.Env, policy, config: SACConfig, episodes: int, seed: int) -> float:
    key = jax.random.PRNGKey(0)
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        done, ret = False, 0.0
        while not done:
            obs32 = np.asarray(obs, np.float32)
            a = np.asarray(act(policy, obs32, key, config, True, act_dim=env.action_space.shape[0]))
            obs, r, term, trunc, _ = env.step(a)
            ret += float(r)
            done = term or trunc
        returns.append(ret)
    return float(np.mean(returns))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--warmup", type=int, default=10_000)
    p.add_argument("--k", type=int, default=20, help="updates per compiled call")
    p.add_argument("--eval-every", type=int, default=10_000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--alpha", type=float, default=0.2)
    p.add_argument("--auto-entropy", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    config = SACConfig(
        lr=args.lr,
        alpha=args.alpha,
        auto_entropy=args.auto_entropy,
        rl_norm=NormalizerConfig(mode="none"),
    )
    env, eval_env = gym.make("HalfCheetah-v5"), gym.make("HalfCheetah-v5")
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    k_init, k_act, k_np = jax.random.split(jax.random.PRNGKey(args.seed), 3)
    state = init_sac(k_init, obs_dim, act_dim, config)
    rng = as_generator(k_np)
    act_keys = np.asarray(jax.random.split(k_act, args.steps))
    buf = ReplayBuffer(
        args.steps,
        {"obs": (obs_dim,), "action": (act_dim,), "reward": (), "next_obs": (obs_dim,), "done": ()},
    )
    peak = matmul_peak()  # the machine's speed drifts: measure the yardstick in the same run
    obs, _ = env.reset(seed=args.seed)
    obs = np.asarray(obs, np.float32)
    log, ep_ret, train_returns = [], 0.0, []
    t0 = time.perf_counter()
    eval_time, learn_start = 0.0, None
    # Steady rate as peer_sbx.py measures it: from 1000 steps after learning starts (compile
    # excluded) to the end, evaluations excluded.
    steady_start, steady_eval = None, 0.0
    for t in range(1, args.steps + 1):
        if t <= args.warmup:
            a = rng.uniform(-1.0, 1.0, act_dim).astype(np.float32)
        else:
            a = np.asarray(act(state, obs, act_keys[t - 1], config))
        nobs, r, term, trunc, _ = env.step(a)
        nobs = np.asarray(nobs, np.float32)
        buf.add(obs=obs, action=a, reward=r, next_obs=nobs, done=float(term))
        ep_ret += float(r)
        obs = nobs
        if term or trunc:
            train_returns.append(ep_ret)
            ep_ret = 0.0
            obs, _ = env.reset()
            obs = np.asarray(obs, np.float32)
        if t == args.warmup:
            learn_start = time.perf_counter()
        if t == args.warmup + 1000:
            steady_start, steady_eval = time.perf_counter(), eval_time
        if t > args.warmup and (t - args.warmup) % args.k == 0:
            batches = buf.sample_stacked(rng, args.k, config.batch_size)
            state, metrics = sac_update_many(state, batches, config)
        if t % args.eval_every == 0:
            te = time.perf_counter()
            ret = evaluate(eval_env, state.policy, config, args.eval_episodes, 10_000 + t)
            eval_time += time.perf_counter() - te
            log.append({"step": t, "test_return": round(ret, 1)})
            elapsed = time.perf_counter() - t0 - eval_time
            print(
                json.dumps(
                    {
                        "step": t,
                        "test_return": round(ret, 1),
                        "train_wall_s": round(elapsed, 1),
                        "load": os.getloadavg()[0],
                    }
                ),
                flush=True,
            )
    wall = time.perf_counter() - t0
    learn_wall = time.perf_counter() - (learn_start or t0) - eval_time
    end = time.perf_counter()
    steady = (
        (args.steps - args.warmup - 1000) / (end - steady_start - (eval_time - steady_eval))
        if steady_start is not None
        else None
    )
    print(
        json.dumps(
            {
                "env": "HalfCheetah-v5",
                "steps": args.steps,
                "warmup": args.warmup,
                "k": args.k,
                "lr": args.lr,
                "alpha": args.alpha,
                "auto_entropy": args.auto_entropy,
                "test_returns": log,
                "final_test_return": log[-1]["test_return"] if log else None,
                "wall_s": round(wall, 1),
                "eval_s": round(eval_time, 1),
                "env_steps_per_s_learning": round((args.steps - args.warmup) / learn_wall, 1),
                "env_steps_per_s_overall": round(args.steps / (wall - eval_time), 1),
                "env_steps_per_s_steady": None if steady is None else round(steady, 1),
                "peak_gflops": round(peak, 1),
                "load_avg_1m": os.getloadavg()[0],
                **device_info(),
            }
        )
    )


if __name__ == "__main__":
    main()
