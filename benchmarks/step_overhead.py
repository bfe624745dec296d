"""What an env step of the co-design loop costs beyond its update: the compiled individual step
(the transition into C, batches sampled on the device, the fused update, the next action, the
diagnostics) against the same fused update called alone, K at a time in one compiled call on
batches already on the device (its per-update cost with dispatch amortised), and against the
same update called alone once a call, as the step makes it (``ratio_single``: what the step's
own work adds; the gap between the two baselines is what calling one update costs).

Both methods run in one process, interleaved round by round (each round times CoSIL's step
and its two baselines, then Co-Adaptation's), so the machine's drift (this machine's matmul
peak moves 40-140 GFLOP/s from run to run, and within minutes) cancels in each round's ratios,
the cost ratio between the methods included. HalfCheetah paper sizes: 23 obs, 6 actions, 8
marker features, C holding 20 episodes of 1000 steps, P 200k rows, D 10 episodes (``--small``:
32-unit networks and 50-step episodes, the code paths only). Prints one
JSON line last: ``{"cosil": {"ratio": ..., "ratio_single": ..., "step_ms": ..., "update_ms":
..., "single_update_ms": ...}, "coadapt": {...}, ...}`` with ``cost_ratio`` (CoSIL's step /
Co-Adaptation's, per round) beside ``update_cost_ratio`` (the same for the updates alone) and
``flop_ratio`` (XLA's FLOPs of the two updates). ``--cpu-time`` with XLA single-threaded
(``XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"``) reads
process CPU time instead of wall time: steadier on a loaded machine.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np
from peak import device_info, matmul_peak

from cosil.agents.device_replay import pack_row, sample
from cosil.agents.sac import SACConfig, init_sac, sac_update_many
from cosil.coadapt import diagnostics
from cosil.coadapt.learner import StepSettings, individual_step
from cosil.coadapt.online import TRANSITION_FIELDS, transition_buffer
from cosil.imitation import Demonstrations
from cosil.imitation.cosil_update import cosil_update_many
from cosil.imitation.demos import sample_demos
from cosil.imitation.sail import SailConfig, init_sail

OBS, ACT, FEAT = 23, 6, 8
#: Episode length (C holds 20 episodes, D 10) and the networks' config fields: the paper's
#: (the configs' defaults), or ``--small``'s (the code paths only, for the test suite:
#: tests/test_step_overhead.py).
SIZES = {
    "paper": {"T": 1000, "sac": {}, "sail": {}},
    "small": {
        "T": 50,
        "sac": {"hidden_sizes": (32, 32), "batch_size": 32},
        "sail": {"hidden_sizes": (32, 32), "batch_size": 16},
    },
}
T, SAC_NET, SAIL_NET = SIZES["paper"]["T"], SIZES["paper"]["sac"], SIZES["paper"]["sail"]
#: wall-clock seconds, or this process's CPU seconds (``--cpu-time``: steadier on a loaded
#: machine when XLA runs single-threaded)
clock = time.perf_counter


def filled(capacity: int, rows: int, stage: int, rng: np.random.Generator):
    buf = transition_buffer(capacity, OBS, ACT, FEAT, stage)
    shapes = buf.shapes
    data = {k: rng.normal(size=(rows, *s)).astype(np.float32) for k, s in shapes.items()}
    data["done"] = np.zeros(rows, np.float32)
    buf.add_rows(data, rows)
    return buf


def a_row(rng: np.random.Generator) -> np.ndarray:
    sizes = {"obs": OBS, "action": ACT, "reward": 1, "next_obs": OBS, "done": 1}
    sizes |= {"feat": FEAT, "next_feat": FEAT}
    return pack_row({k: rng.normal(size=sizes[k]) for k in TRANSITION_FIELDS})


class Case:
    """One method: ``steps(n)`` runs n compiled env steps as the loop does (each waits for its
    action); ``updates()`` runs the same fused update k times in one call, ``single(n)`` n
    times one update a call (as the step makes it)."""

    def __init__(self, imitate: bool, k: int, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.rng, self.imitate, self.k = rng, imitate, k
        sac = SACConfig(omega=0.1 if imitate else 0.0, **SAC_NET)
        sail = SailConfig(design_dim=6, **SAIL_NET)
        self.s = StepSettings(sac, SACConfig(omega=0.0, **SAC_NET), sail, 1, (sac.batch_size,))
        key = jax.random.PRNGKey(seed)
        self.agent = init_sac(key, OBS, ACT, sac, use_il=imitate)
        self.sail = init_sail(jax.random.PRNGKey(1), FEAT, sail) if imitate else None
        self.C = filled(20 * T, 20 * T - T, T, rng)
        episodes = [rng.normal(size=(T + 1, FEAT)) for _ in range(10)]
        self.demos = Demonstrations(episodes, list(range(10))).on_device(10 * T)
        self.diag = diagnostics.zeros()
        self.rows = [jnp.asarray(a_row(rng)) for _ in range(8)]  # host copies are the loop's
        self.host_rows = [np.asarray(r) for r in self.rows]
        self.batches = sample(self.C.buf, jax.random.PRNGKey(2), (k, sac.batch_size))
        self.experts = sample_demos(self.demos, jax.random.PRNGKey(3), (k, sail.batch_size))
        self.one = jax.tree_util.tree_map(lambda x: x[:1], (self.batches, self.experts))

    def steps(self, n: int) -> float:
        """Seconds per compiled env step (stage emptied every T steps, as every episode)."""
        t = clock()
        for i in range(n):
            if self.C.stage.size >= T - 1:  # an episode's worth: empty the stage (no timing)
                self.C.stage = self.C.stage.replace(ptr=jnp.int32(0), size=jnp.int32(0))
            key = np.asarray([i, 7], np.uint32)
            self.agent, self.sail, self.C.stage, action, self.diag = individual_step(
                self.agent, self.sail, self.C.buf, self.C.stage, None,
                self.demos if self.imitate else None,
                self.host_rows[i % 8], key, self.diag, self.s, True, self.imitate,
            )  # fmt: skip
            np.asarray(action)  # the loop needs the action on the host for the env
        return (clock() - t) / n

    def updates(self) -> float:
        """Seconds per update of the fused update alone (k per compiled call)."""
        t = clock()
        jax.block_until_ready(self._update(self.batches, self.experts))
        return (clock() - t) / self.k

    def single(self, n: int) -> float:
        """Seconds per update of the fused update alone, one a call (each waited for)."""
        t = clock()
        for _ in range(n):
            jax.block_until_ready(self._update(*self.one))
        return (clock() - t) / n

    def _update(self, batches, experts):
        if self.imitate:
            self.agent, self.sail, m = cosil_update_many(
                self.agent, self.sail, batches, experts, self.s.sac, self.s.sail
            )
        else:
            self.agent, m = sac_update_many(self.agent, batches, self.s.sac_rl_only)
        return m


def update_flops(case: Case) -> float:
    """XLA's FLOP count of one fused update (the first of the case's batches)."""
    one = jax.tree_util.tree_map(lambda x: x[:1], case.batches)
    if case.imitate:
        ex = jax.tree_util.tree_map(lambda x: x[:1], case.experts)
        lowered = cosil_update_many.lower(case.agent, case.sail, one, ex, case.s.sac, case.s.sail)
    else:
        lowered = sac_update_many.lower(case.agent, one, case.s.sac_rl_only)
    cost = lowered.compile().cost_analysis()
    return float((cost[0] if isinstance(cost, list | tuple) else cost)["flops"])


def measure(cases: dict[str, Case], rounds: int, n: int) -> dict:
    """Each round times every case in turn (step, amortised update, single update), so both
    baselines and both methods share the round's machine state: ``ratio`` is step / update
    with dispatch amortised (k a call), ``ratio_single`` step / the update alone called once a
    step, as the step calls it (what the step adds to it), and ``cost_ratio`` CoSIL's step /
    Co-Adaptation's in the same round; each the median over rounds."""
    for case in cases.values():
        case.steps(3)
        case.updates()
        case.single(3)  # compile all three
    times = {name: {"step": [], "update": [], "single": []} for name in cases}
    for _ in range(rounds):
        for name, case in cases.items():
            times[name]["step"].append(case.steps(n))
            times[name]["update"].append(case.updates())
            times[name]["single"].append(case.single(n))
    out = {name: _summary(t) for name, t in times.items()}
    cosil, coadapt = times["cosil"], times["coadapt"]
    costs = [a / b for a, b in zip(cosil["step"], coadapt["step"], strict=True)]
    updates = [a / b for a, b in zip(cosil["update"], coadapt["update"], strict=True)]
    out["cost_ratio"] = _median(costs)
    out["cost_ratio_range"] = [round(min(costs), 3), round(max(costs), 3)]
    out["update_cost_ratio"] = _median(updates)
    return out


def _summary(t: dict[str, list[float]]) -> dict:
    ratios = [s / u for s, u in zip(t["step"], t["update"], strict=True)]
    ratios_single = [s / u for s, u in zip(t["step"], t["single"], strict=True)]
    return {
        "ratio": _median(ratios),
        "ratio_range": [round(min(ratios), 3), round(max(ratios), 3)],
        "ratio_single": _median(ratios_single),
        "ratio_single_range": [round(min(ratios_single), 3), round(max(ratios_single), 3)],
        "step_ms": _median(t["step"], 1e3),
        "update_ms": _median(t["update"], 1e3),
        "single_update_ms": _median(t["single"], 1e3),
    }


def _median(xs: list[float], scale: float = 1.0) -> float:
    return round(scale * statistics.median(xs), 3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--steps", type=int, default=120, help="env steps per round")
    parser.add_argument("--cpu-time", action="store_true", help="time by process CPU time")
    parser.add_argument("--small", action="store_true", help="tiny sizes (the code paths only)")
    args = parser.parse_args()
    global T, SAC_NET, SAIL_NET, clock
    size = SIZES["small" if args.small else "paper"]
    T, SAC_NET, SAIL_NET = size["T"], size["sac"], size["sail"]
    if args.cpu_time:
        clock = time.process_time
    peak_before = matmul_peak(chain=100, repeats=3)
    cases = {"cosil": Case(True, args.steps), "coadapt": Case(False, args.steps)}
    out = measure(cases, args.rounds, args.steps)
    flops = {name: update_flops(case) for name, case in cases.items()}
    out["flop_ratio"] = round(flops["cosil"] / flops["coadapt"], 3)
    out["clock"] = "cpu" if args.cpu_time else "wall"
    out["sizes"] = "small" if args.small else "paper"
    out["peak_gflops"] = [round(peak_before, 1), round(matmul_peak(chain=100, repeats=3), 1)]
    print(json.dumps(out | device_info()))


if __name__ == "__main__":
    main()
