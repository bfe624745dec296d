"""Seconds per 1000-step HalfCheetah training episode (one update per step) for ``coadapt``
and ``cosil``, broken down into physics, the compiled step (the transition into C, the
updates, the next action; SAIL's share of it) and the first action, plus one paper-size PSO
design step. Prints one JSON object on its last line:

``{"coadapt": {"episode_s": ..., "breakdown": {...}}, "cosil": {...}, "cost_ratio": ...,
"flop_ratio": ..., "pso_step_s": ..., "device": ..., "jax": ...}``

The FLOP ratio is XLA's cost analysis of one fused CoSIL update over one SAC update. Each
episode figure is the median of ``--repeats`` episodes after a warm-up episode (compilation).
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings

import jax
import numpy as np
from peak import device_info

from cosil.coadapt import online
from cosil.coadapt.loop import CoDesignRun, Hooks
from cosil.coadapt.presets import make_config
from cosil.imitation import Demonstrations


class Timer:
    """Wraps callables and sums the seconds spent in each."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def wrap(self, name: str, fn):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            out = fn(*args, **kwargs)
            jax.block_until_ready(out)
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start
            return out

        return timed


def setup(method: str, pso: bool = True, **overrides) -> CoDesignRun:
    """A paper-size HalfCheetah run of ``method`` with C and P prefilled (``overrides``: config
    changes, e.g. ``max_episode_steps`` for a shorter episode)."""
    overrides = {"random_steps": 0, "buffer_capacity": 200_000} | overrides
    config = make_config("halfcheetah", method, "paper", seed=0, **overrides)
    run = CoDesignRun(config, Hooks(log=lambda _m: None))
    if run.learner.use_il:  # stand-in demonstrations: the cost does not depend on their content
        rng = np.random.default_rng(0)
        shape = (config.schedule.max_episode_steps + 1, run.feat_dim)
        episodes = [rng.normal(size=shape).astype(np.float32) for _ in range(10)]
        run.D = Demonstrations(episodes, rng.normal(size=10).tolist())
    rng = np.random.default_rng(1)
    n = 2000  # enough transitions in C for every batch
    fields = run.C.arrays
    rows = {k: rng.normal(size=(n, *a.shape[1:])).astype(np.float32) for k, a in fields.items()}
    run.C.add_rows(rows, n)
    run.P.add_rows(rows, n)
    return run


def train_episode(run: CoDesignRun) -> online.Episode:
    """One training episode of ``run``'s individual agent, one update a step."""
    run.key, key = jax.random.split(run.key)
    return online.train_episode(
        run.env,
        run.learner,
        run.individual,
        run.C,
        run.P,
        run.D,
        run.rng,
        key,
        imitate=run.learner.use_il,
    )


def episode_seconds(run: CoDesignRun, repeats: int) -> tuple[float, dict[str, float]]:
    learner, timer = run.learner, Timer()
    env_step = run.env.step
    run.env.step = timer.wrap("physics", env_step)
    learner.act = timer.wrap("policy", learner.act)
    # One compiled call per env step: the transition into C, the updates, the next action.
    online.individual_step = timer.wrap("step", online.individual_step)
    totals, parts = [], []
    for i in range(repeats + 1):
        timer.seconds.clear()
        start = time.perf_counter()
        ep = train_episode(run)
        if learner.use_il:
            timer.wrap("il_return", learner.episode_imitation_return)(
                run.individual.sail, run.D, ep.features, run.rng
            )
        if i:  # the first episode compiles
            totals.append(time.perf_counter() - start)
            parts.append(dict(timer.seconds))
        run.C.truncate(2000)  # keep C's size (and cost) fixed
    median = int(np.argsort(totals)[len(totals) // 2])
    breakdown = {k: round(v, 3) for k, v in parts[median].items()}
    breakdown["other"] = round(totals[median] - sum(parts[median].values()), 3)
    return float(totals[median]), breakdown


def sail_share(run: CoDesignRun, updates_s: float) -> float:
    """Seconds of the episode's updates spent on SAIL: as many critic updates, timed alone."""
    from cosil.imitation import sail_update_many
    from cosil.imitation.sail import transitions

    learner, rng, n = run.learner, np.random.default_rng(0), run.config.schedule.max_episode_steps
    b = learner.sail.batch_size
    idx = rng.integers(0, len(run.C), size=(n, b))
    feat, next_feat = np.asarray(run.C.arrays["feat"]), np.asarray(run.C.arrays["next_feat"])
    agent = transitions(feat[idx], next_feat[idx])
    expert = run.D.sample(rng, b, n)
    expert = transitions(expert["feat"], expert["next_feat"])
    key = jax.random.PRNGKey(0)
    jax.block_until_ready(sail_update_many(run.individual.sail, agent, expert, key, learner.sail))
    start = time.perf_counter()
    jax.block_until_ready(sail_update_many(run.individual.sail, agent, expert, key, learner.sail))
    return min(time.perf_counter() - start, updates_s)


def flop_ratio(cosil_run: CoDesignRun, coadapt_run: CoDesignRun) -> float:
    from cosil.agents import sac_update_many
    from cosil.imitation import cosil_update_many

    def flops(fn, *args) -> float:
        return float(fn.lower(*args).compile().cost_analysis()["flops"])

    rng = np.random.default_rng(0)
    b = {k: np.asarray(a[:256])[None] for k, a in coadapt_run.C.arrays.items()}
    sac = flops(sac_update_many, coadapt_run.individual.agent, b, coadapt_run.learner.sac)
    c = cosil_run
    experts = c.D.sample(rng, c.learner.sail.batch_size, 1)
    full = flops(
        cosil_update_many,
        c.individual.agent,
        c.individual.sail,
        b,
        experts,
        c.learner.sac,
        c.learner.sail,
    )
    return full / sac


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-pso", action="store_true", help="skip the PSO design step")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    out: dict = {}
    runs = {}
    for method in ("coadapt", "cosil"):
        runs[method] = run = setup(method, not args.no_pso)
        seconds, breakdown = episode_seconds(run, args.repeats)
        if run.learner.use_il:
            breakdown["sail"] = round(sail_share(run, breakdown["step"]), 3)
        out[method] = {"episode_s": round(seconds, 3), "breakdown": breakdown}
        print(method, out[method], flush=True)
    out["cost_ratio"] = round(out["cosil"]["episode_s"] / out["coadapt"]["episode_s"], 3)
    out["flop_ratio"] = round(flop_ratio(runs["cosil"], runs["coadapt"]), 3)
    if not args.no_pso:
        run = runs["cosil"]
        run.progress.episode = 32
        run.start_obs[:32] = np.asarray(run.C.arrays["obs"][:32])
        run.optimise_design()  # compile
        start = time.perf_counter()
        run.optimise_design()
        out["pso_step_s"] = round(time.perf_counter() - start, 3)
    out["load_avg_1min"] = round(os.getloadavg()[0], 2)
    print(json.dumps(out | device_info()))


if __name__ == "__main__":
    main()
