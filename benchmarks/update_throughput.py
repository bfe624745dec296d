"""Update throughput of plain SAC and the full CoSIL update, against this machine's matmul peak.

Peak = GFLOP/s of a float32 256x256 @ 256x256 matmul on the same XLA CPU backend (same thread
count), measured in this run. FLOPs per update come from XLA's cost analysis of one compiled
update. Updates run K at a time in one compiled call, batches sampled from preallocated replay
buffers on the host right before each call (overlapping the previous call's compute).
Shapes: HalfCheetah with the design appended (17 + 6 = 23 obs), 6 actions, 8 marker features.
The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import jax
import numpy as np
from peak import device_info, matmul_peak

from cosil.agents.replay import ReplayBuffer
from cosil.agents.sac import SACConfig, init_sac, sac_update, sac_update_many
from cosil.imitation.cosil_update import cosil_update, cosil_update_many
from cosil.imitation.demos import Demonstrations
from cosil.imitation.sail import SailConfig, init_sail

OBS, ACT, FEAT = 23, 6, 8


def make_buffer(rng: np.random.Generator, n: int) -> ReplayBuffer:
    buf = ReplayBuffer(
        n,
        {
            "obs": (OBS,),
            "action": (ACT,),
            "reward": (),
            "next_obs": (OBS,),
            "done": (),
            "feat": (FEAT,),
            "next_feat": (FEAT,),
        },
    )
    buf.add_batch(
        {k: rng.normal(size=(n, *a.shape[1:])).astype(np.float32) for k, a in buf.arrays.items()}
        | {"done": np.zeros(n, np.float32)}
    )
    return buf


def flops_of(fn, *args, **kw) -> float:
    cost = jax.jit(fn, static_argnames=tuple(kw)).lower(*args, **kw).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list | tuple) else cost
    return float(cost["flops"])


def time_loop(step, repeats: int, calls: int, k: int, flops: float) -> tuple[float, float, list]:
    """Median updates/s, median paired fraction of peak, and the peaks measured.

    A short peak measurement precedes every repeat, so on a shared machine each rate is paired
    with the peak available at that moment."""
    step()  # compile / warm
    rates, fracs, peaks = [], [], []
    for _ in range(repeats):
        peak = matmul_peak(chain=100, repeats=1)
        t = time.perf_counter()
        for _ in range(calls):
            out = step()
        jax.block_until_ready(out)
        rate = calls * k / (time.perf_counter() - t)
        rates.append(rate)
        peaks.append(peak)
        fracs.append(rate * flops / (peak * 1e9))
    return statistics.median(rates), statistics.median(fracs), peaks


def sac_case(
    buf: ReplayBuffer, rng: np.random.Generator, key: jax.Array, k: int, net: dict | None = None
):
    """Plain SAC (omega = 0, no il stream): ``(step, flops)``; ``step()`` makes ``k`` updates,
    ``flops()`` is XLA's count for one update (compiles it, so it is only called when needed).
    ``net``: SACConfig fields (``hidden_sizes``, ``batch_size``) other than the paper's."""
    cfg = SACConfig(**(net or {}))
    fields = ("obs", "action", "reward", "next_obs", "done")
    state = {"s": init_sac(key, OBS, ACT, cfg, use_il=False)}

    def step():
        b = buf.sample_stacked(rng, k, cfg.batch_size)
        state["s"], m = sac_update_many(state["s"], {f: b[f] for f in fields}, cfg)
        return m

    def flops() -> float:
        one = {f: v for f, v in buf.sample(rng, cfg.batch_size).items() if f in fields}
        return flops_of(sac_update.__wrapped__, state["s"], one, config=cfg)

    return step, flops


def cosil_case(
    buf: ReplayBuffer,
    demos: Demonstrations,
    rng: np.random.Generator,
    key: jax.Array,
    k: int,
    net: dict | None = None,
):
    """CoSIL: 4 critics + actor + SAIL critic with gradient penalty; as :func:`sac_case`
    (``net`` sets the SAIL critic's ``hidden_sizes`` and ``batch_size`` too)."""
    cfg, sail_cfg = SACConfig(omega=0.1, **(net or {})), SailConfig(**(net or {}))
    st = {
        "s": init_sac(key, OBS, ACT, cfg, use_il=True),
        "t": init_sail(jax.random.PRNGKey(1), FEAT, sail_cfg),
    }

    def step():
        b = buf.sample_stacked(rng, k, cfg.batch_size)
        e = demos.sample(rng, sail_cfg.batch_size, k=k)
        st["s"], st["t"], m = cosil_update_many(st["s"], st["t"], b, e, cfg, sail_cfg)
        return m

    def flops() -> float:
        one = buf.sample(rng, cfg.batch_size)
        ex = demos.sample(rng, sail_cfg.batch_size)
        fn = cosil_update.__wrapped__
        return flops_of(fn, st["s"], st["t"], one, ex, sac_config=cfg, sail_config=sail_cfg)

    return step, flops


def make_demos(rng: np.random.Generator) -> Demonstrations:
    return Demonstrations([rng.normal(size=(1000, FEAT)) for _ in range(10)], np.arange(10.0))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--k", type=int, default=50, help="updates per compiled call")
    p.add_argument("--calls", type=int, default=6, help="calls per repeat")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--buffer", type=int, default=100_000)
    args = p.parse_args()
    k = args.k
    rng = np.random.default_rng(0)
    buf = make_buffer(rng, args.buffer)
    demos = make_demos(rng)
    key = jax.random.PRNGKey(0)
    load_before = os.getloadavg()[0]
    peak = matmul_peak()

    sac_step, sac_flops_fn = sac_case(buf, rng, key, k)
    sac_flops = sac_flops_fn()
    sac_rate, sac_frac, p1 = time_loop(sac_step, args.repeats, args.calls, k, sac_flops)
    cos_step, cos_flops_fn = cosil_case(buf, demos, rng, key, k)
    cos_flops = cos_flops_fn()
    cos_rate, cos_frac, p2 = time_loop(cos_step, args.repeats, args.calls, k, cos_flops)
    peak_after = matmul_peak()

    peak = statistics.median([peak, peak_after, *p1, *p2])

    def entry(rate: float, flops: float, paired: float) -> dict:
        return {
            "updates_per_s": round(rate, 1),
            "flops_per_update": int(flops),
            "fraction_of_peak": round(rate * flops / (peak * 1e9), 3),
            "fraction_of_peak_paired": round(paired, 3),
        }

    print(
        json.dumps(
            {
                "peak_gflops": round(peak, 1),
                "peak_gflops_samples": [round(x, 1) for x in [*p1, *p2, peak_after]],
                "threads": os.cpu_count(),
                "k": k,
                "load_avg_1m_before": load_before,
                "load_avg_1m_after": os.getloadavg()[0],
                **device_info(),
                "sac": entry(sac_rate, sac_flops, sac_frac),
                "cosil": entry(cos_rate, cos_flops, cos_frac),
            }
        )
    )


if __name__ == "__main__":
    main()
