"""Seconds for one paper-size PSO design step (Eq. 14 surrogate) on this machine.

A freshly initialised population agent of the paper's size (``cosil.agents.init_sac``: policy
and twin critics of 2 x 256, ``--layers 3`` for the authors' 3 x 256; HalfCheetah: 17 state
entries + 6 design entries, 6 actions) gives ``q_fn`` = min over the twin critics at the
tanh-squashed policy mean, exactly as the co-design loop evaluates Eq. 14.
PSO: 700 particles, 250 iterations, 32 start states (Co-Adaptation's R0 sample).
Compilation is timed separately (ahead-of-time lower + compile); after one warm-up run the step
time is the mean of ``--repeats`` runs with fresh critic parameters (no recompilation, as at a
real design step). Last line of stdout is JSON; the figures depend on other load on the cores.

``--robot`` takes the robot's real sizes and start observations, and ``--compare-rules`` times
the start-state rules of Eq. 14 (``surrogate_states``: the candidate's own start states against
the swapped ones) round by round, so machine drift cancels in their ratio.

    .venv/bin/python benchmarks/pso_step.py [--with-il] [--states 256 --chunk 100]
    .venv/bin/python benchmarks/pso_step.py --robot walker --compare-rules --repeats 3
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

import cosil
from cosil.agents import SACConfig, init_sac
from cosil.coadapt.learner import PopulationQ
from cosil.design import PSO, PSOConfig, design_objective

STATE_DIM, DESIGN_DIM, ACTION_DIM = 17, 6, 6


def make_agent(key: jax.Array, with_il: bool, layers: int, obs_dim: int, act_dim: int):
    """A fresh population agent as the co-design loop builds it (cosil.agents.init_sac)."""
    config = SACConfig(hidden_sizes=(256,) * layers, omega=0.5 if with_il else 0.0)
    state = init_sac(key, obs_dim, act_dim, config, use_il=with_il)
    return Partial(PopulationQ(config), state)


def robot_starts(robot: str, states: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, object]:
    """Start observations of ``states`` random designs of ``robot``, its box, action size and
    start-state rule."""
    env = cosil.envs.make(robot).unwrapped
    lo, hi = env.design_space.low, env.design_space.high
    rng = np.random.default_rng(0)
    starts = [env.reset(seed=i, options={"design": lo + rng.random(lo.size) * (hi - lo)})[0]
              for i in range(states)]  # fmt: skip
    rule = env.start_obs_rule()
    return np.asarray(starts, np.float32), lo, hi, env.action_space.shape[0], rule


def pso_seconds(
    particles: int = 700,
    iterations: int = 250,
    states: int = 32,
    *,
    with_il: bool = False,
    layers: int = 2,
    chunk: int | None = None,
    repeats: int = 1,
    robot: str | None = None,
    rules: tuple[str, ...] = ("swapped",),
) -> dict:
    """Compile, warm up, then time ``repeats`` PSO design steps per start-state rule, the rules
    alternating within each round (see the module docstring)."""
    key = jax.random.key(0)
    k_params, k_states, k_run = jax.random.split(key, 3)
    if robot is None:  # HalfCheetah's sizes with random start observations
        default = np.array([0.145, 0.15, 0.094, 0.133, 0.106, 0.07], dtype=np.float32)
        lower, upper = 0.5 * default, 2.0 * default  # the authors' design bounds
        starts = jax.random.normal(k_states, (states, STATE_DIM + DESIGN_DIM))
        act_dim, start_rule = ACTION_DIM, None
    else:
        starts, lower, upper, act_dim, start_rule = robot_starts(robot, states)
    obs_dim, d = starts.shape[1], lower.size
    omega = 0.5 if with_il else 0.0
    pso = PSO(PSOConfig(n_particles=particles, iterations=iterations))

    def objective(params_key: jax.Array, rule: str):
        q_fn = make_agent(params_key, with_il, layers, obs_dim, act_dim)
        chosen = start_rule if rule == "candidate" else None
        return design_objective(q_fn, starts, (obs_dim - d, obs_dim), omega, chunk, chosen)

    out: dict = {}
    for rule in rules:
        t0 = time.perf_counter()
        pso.lowered(objective(k_params, rule), lower, upper, k_run).compile()
        # Warm-up run (fills the jit cache); the timed runs use new critic parameters, as at
        # the next design step: a Partial-bound q_fn must reuse the executable.
        first = pso.optimise(objective(k_params, rule), lower, upper, jax.random.fold_in(k_run, 1))
        out[rule] = {"compile_s": time.perf_counter() - t0, "first_call_s": first.wall_s, "t": []}
    for r in range(repeats):
        for rule in rules:
            fn = objective(jax.random.fold_in(k_params, 1 + r), rule)
            res = pso.optimise(fn, lower, upper, jax.random.fold_in(k_run, 2 + r))
            out[rule]["t"].append(res.wall_s)
    for rule in rules:
        times = out[rule].pop("t")
        print(f"{rule}: steady {np.round(times, 2).tolist()} s")
        out[rule] = {k: round(v, 3) for k, v in out[rule].items()} | {
            "pso_step_s": round(float(np.mean(times)), 3)
        }
    step_s = out[rules[0]]["pso_step_s"]
    result = {
        "pso_step_s": step_s,
        "evaluations": res.evaluations,
        "compile_s": out[rules[0]]["compile_s"],
        "first_call_s": out[rules[0]]["first_call_s"],
        "particles": particles,
        "iterations": iterations,
        "start_states": states,
        "surrogate_rows_per_s": round(res.evaluations * states / step_s),
        "with_il": with_il,
        "hidden_layers": layers,
        "robot": robot or "halfcheetah-sizes",
    }
    if len(rules) > 1:
        result["rules"] = out
        result["candidate_over_swapped"] = round(
            out["candidate"]["pso_step_s"] / out["swapped"]["pso_step_s"], 3
        )
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=700)
    ap.add_argument("--iterations", type=int, default=250)
    ap.add_argument("--states", type=int, default=32)
    ap.add_argument("--chunk", type=int, default=None, help="particles per surrogate call")
    ap.add_argument("--with-il", action="store_true", help="CoSIL: add the IL twin pair")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--layers", type=int, default=2, help="hidden layers (paper 2, authors 3)")
    ap.add_argument("--robot", default=None, help="a robot's sizes and start states")
    ap.add_argument(
        "--compare-rules", action="store_true", help="time candidate against swapped (--robot)"
    )
    args = ap.parse_args()
    if args.compare_rules and args.robot is None:
        ap.error("--compare-rules needs --robot (the rule is the robot's)")
    out = pso_seconds(
        args.particles,
        args.iterations,
        args.states,
        with_il=args.with_il,
        layers=args.layers,
        chunk=args.chunk,
        repeats=args.repeats,
        robot=args.robot,
        rules=("swapped", "candidate") if args.compare_rules else ("swapped",),
    )
    print(json.dumps(out | device_info() | {"load_avg_1min": round(os.getloadavg()[0], 2)}))


if __name__ == "__main__":
    main()
