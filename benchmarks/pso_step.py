"""Seconds for one paper-size PSO design step (Eq. 14 surrogate) on this machine.

A random-initialised SAC population agent of the paper's size (policy 3 x 256 ReLU with a
Gaussian head over 6 actions, twin critics 3 x 256 on obs(23) + action(6); HalfCheetah: 17 state
entries + 6 design entries) gives ``q_fn`` = min over the twin critics at the tanh-squashed policy
mean. PSO: 700 particles, 250 iterations, 32 start states (Co-Adaptation's R0 sample).
Compilation is timed separately (ahead-of-time lower + compile); after one warm-up run the step
time is the mean of ``--repeats`` runs with fresh critic parameters (no recompilation, as at a
real design step). Last line of stdout is JSON; the figures depend on other load on the cores.

    .venv/bin/python benchmarks/pso_step.py [--with-il] [--states 256 --chunk 100]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from jax.tree_util import Partial

from cosil.design import PSO, PSOConfig, design_objective

STATE_DIM, DESIGN_DIM, ACTION_DIM, HIDDEN = 17, 6, 6, 256


class MLP(nn.Module):
    """3 hidden ReLU layers of 256, as in the authors' SAC networks."""

    out: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for _ in range(3):
            x = nn.relu(nn.Dense(HIDDEN)(x))
        return nn.Dense(self.out)(x)


POLICY = MLP(2 * ACTION_DIM)  # mean and log-std heads
CRITIC = MLP(1)


def twin_min(critic_params: dict, obs: jax.Array, action: jax.Array) -> jax.Array:
    """Clipped double-Q: min over the two critics of a twin pair (params stacked on axis 0)."""
    x = jnp.concatenate([obs, action], axis=-1)
    q = jax.vmap(CRITIC.apply, in_axes=(0, None))(critic_params, x)[..., 0]
    return q.min(axis=0)


def q_min(params: dict, obs: jax.Array) -> tuple[jax.Array, jax.Array | None]:
    """The agent's q_fn: twin-critic minima at the deterministic (mean) policy action."""
    mean = POLICY.apply(params["policy"], obs)[:, :ACTION_DIM]
    action = jnp.tanh(mean)
    q_rl = twin_min(params["q_rl"], obs, action)
    q_il = twin_min(params["q_il"], obs, action) if "q_il" in params else None
    return q_rl, q_il


def make_params(key: jax.Array, with_il: bool) -> dict:
    obs_dim = STATE_DIM + DESIGN_DIM
    k_pi, k_rl, k_il = jax.random.split(key, 3)
    x_obs = jnp.zeros((1, obs_dim))
    x_sa = jnp.zeros((1, obs_dim + ACTION_DIM))
    params = {
        "policy": POLICY.init(k_pi, x_obs),
        "q_rl": jax.vmap(lambda k: CRITIC.init(k, x_sa))(jax.random.split(k_rl, 2)),
    }
    if with_il:
        params["q_il"] = jax.vmap(lambda k: CRITIC.init(k, x_sa))(jax.random.split(k_il, 2))
    return params


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=700)
    ap.add_argument("--iterations", type=int, default=250)
    ap.add_argument("--states", type=int, default=32)
    ap.add_argument("--chunk", type=int, default=None, help="particles per surrogate call")
    ap.add_argument("--with-il", action="store_true", help="CoSIL: add the IL twin pair")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()

    key = jax.random.key(0)
    k_params, k_states, k_run = jax.random.split(key, 3)
    default = np.array([0.145, 0.15, 0.094, 0.133, 0.106, 0.07], dtype=np.float32)
    lower, upper = 0.5 * default, 2.0 * default  # the authors' design bounds
    states = jax.random.normal(k_states, (args.states, STATE_DIM + DESIGN_DIM))
    omega = 0.5 if args.with_il else 0.0
    params = make_params(k_params, args.with_il)
    objective = design_objective(
        Partial(q_min, params), states, slice(STATE_DIM, None), omega, chunk=args.chunk
    )
    pso = PSO(PSOConfig(n_particles=args.particles, iterations=args.iterations))

    t0 = time.perf_counter()
    pso.lowered(objective, lower, upper, k_run).compile()
    compile_s = time.perf_counter() - t0
    # Warm-up run (fills the jit cache), then new critic parameters, as at the next design step:
    # a Partial-bound q_fn must reuse the executable, so the timed runs do not compile.
    first = pso.optimise(objective, lower, upper, jax.random.fold_in(k_run, 1))
    params2 = make_params(jax.random.fold_in(k_params, 1), args.with_il)
    objective = design_objective(
        Partial(q_min, params2), states, slice(STATE_DIM, None), omega, chunk=args.chunk
    )
    times = []
    for r in range(args.repeats):
        res = pso.optimise(objective, lower, upper, jax.random.fold_in(k_run, 2 + r))
        times.append(res.wall_s)
    step_s = float(np.mean(times))
    print(
        f"first call (compile + run) {first.wall_s:.2f} s, steady {times}, "
        f"best {res.best_value:.4f} at {np.round(res.best_design, 4).tolist()}"
    )
    assert first.evaluations == res.evaluations
    print(
        json.dumps(
            {
                "pso_step_s": round(step_s, 3),
                "evaluations": res.evaluations,
                "compile_s": round(compile_s, 3),
                "first_call_s": round(first.wall_s, 3),
                "particles": args.particles,
                "iterations": args.iterations,
                "start_states": args.states,
                "surrogate_rows_per_s": round(res.evaluations * args.states / step_s),
                "with_il": args.with_il,
                "devices": str(jax.devices()[0].platform),
                "load_avg_1min": round(os.getloadavg()[0], 2),
            }
        )
    )


if __name__ == "__main__":
    main()
