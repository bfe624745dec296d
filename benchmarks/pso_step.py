"""Seconds for one paper-size PSO design step (Eq. 14 surrogate) on this machine.

A freshly initialised population agent of the paper's size (``cosil.agents.init_sac``: policy
and twin critics of 2 x 256, ``--layers 3`` for the authors' 3 x 256; HalfCheetah: 17 state
entries + 6 design entries, 6 actions) gives ``q_fn`` = min over the twin critics at the
tanh-squashed policy mean, exactly as the co-design loop evaluates Eq. 14.
PSO: 700 particles, 250 iterations, 32 start states (Co-Adaptation's R0 sample).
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

import jax
import numpy as np
from jax.tree_util import Partial
from peak import device_info

from cosil.agents import SACConfig, init_sac
from cosil.coadapt.learner import PopulationQ
from cosil.design import PSO, PSOConfig, design_objective

STATE_DIM, DESIGN_DIM, ACTION_DIM = 17, 6, 6


def make_agent(key: jax.Array, with_il: bool, layers: int):
    """A fresh population agent as the co-design loop builds it (cosil.agents.init_sac)."""
    config = SACConfig(hidden_sizes=(256,) * layers, omega=0.5 if with_il else 0.0)
    state = init_sac(key, STATE_DIM + DESIGN_DIM, ACTION_DIM, config, use_il=with_il)
    return Partial(PopulationQ(config), state)


def pso_seconds(
    particles: int = 700,
    iterations: int = 250,
    states: int = 32,
    *,
    with_il: bool = False,
    layers: int = 2,
    chunk: int | None = None,
    repeats: int = 1,
) -> dict:
    """Compile, warm up, then time ``repeats`` PSO design steps (see the module docstring)."""
    key = jax.random.key(0)
    k_params, k_states, k_run = jax.random.split(key, 3)
    default = np.array([0.145, 0.15, 0.094, 0.133, 0.106, 0.07], dtype=np.float32)
    lower, upper = 0.5 * default, 2.0 * default  # the authors' design bounds
    starts = jax.random.normal(k_states, (states, STATE_DIM + DESIGN_DIM))
    omega = 0.5 if with_il else 0.0
    q_fn = make_agent(k_params, with_il, layers)
    objective = design_objective(q_fn, starts, slice(STATE_DIM, None), omega, chunk=chunk)
    pso = PSO(PSOConfig(n_particles=particles, iterations=iterations))

    t0 = time.perf_counter()
    pso.lowered(objective, lower, upper, k_run).compile()
    compile_s = time.perf_counter() - t0
    # Warm-up run (fills the jit cache), then new critic parameters, as at the next design step:
    # a Partial-bound q_fn must reuse the executable, so the timed runs do not compile.
    first = pso.optimise(objective, lower, upper, jax.random.fold_in(k_run, 1))
    q_fn = make_agent(jax.random.fold_in(k_params, 1), with_il, layers)
    objective = design_objective(q_fn, starts, slice(STATE_DIM, None), omega, chunk=chunk)
    times = []
    for r in range(repeats):
        res = pso.optimise(objective, lower, upper, jax.random.fold_in(k_run, 2 + r))
        times.append(res.wall_s)
    step_s = float(np.mean(times))
    print(
        f"first call (compile + run) {first.wall_s:.2f} s, steady {times}, "
        f"best {res.best_value:.4f} at {np.round(res.best_design, 4).tolist()}"
    )
    assert first.evaluations == res.evaluations
    return {
        "pso_step_s": round(step_s, 3),
        "evaluations": res.evaluations,
        "compile_s": round(compile_s, 3),
        "first_call_s": round(first.wall_s, 3),
        "particles": particles,
        "iterations": iterations,
        "start_states": states,
        "surrogate_rows_per_s": round(res.evaluations * states / step_s),
        "with_il": with_il,
        "hidden_layers": layers,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=700)
    ap.add_argument("--iterations", type=int, default=250)
    ap.add_argument("--states", type=int, default=32)
    ap.add_argument("--chunk", type=int, default=None, help="particles per surrogate call")
    ap.add_argument("--with-il", action="store_true", help="CoSIL: add the IL twin pair")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--layers", type=int, default=2, help="hidden layers (paper 2, authors 3)")
    args = ap.parse_args()
    out = pso_seconds(
        args.particles,
        args.iterations,
        args.states,
        with_il=args.with_il,
        layers=args.layers,
        chunk=args.chunk,
        repeats=args.repeats,
    )
    print(json.dumps(out | device_info() | {"load_avg_1min": round(os.getloadavg()[0], 2)}))


if __name__ == "__main__":
    main()
