"""Recompute every number the study's README quotes from the files committed beside it:
``sweep.json``, ``summary.json``, ``report/report.json``, ``design_exploration.jsonl`` and
``bootstrap-2/``. The run directories are gone, so nothing here reads them.

    python docs/results/halfcheetah-cosil-coadapt/recompute.py

Scores are the report's (``design_score`` of each design's episodes, recomputed by
``cosil report`` when it was made). The paired statistics use :mod:`cosil.analysis.paired` on
the designs that ``report.json`` lists per run. Settings come from the sweep's grid in
``sweep.json`` through :func:`cosil.coadapt.presets.make_config` (presets unchanged since the
runs' commit).
"""

from __future__ import annotations

import datetime as dt
import json
import re
from pathlib import Path

import numpy as np
from scipy import stats

from cosil.analysis import intervals, paired
from cosil.analysis.results import DesignRecord, RunData
from cosil.coadapt.presets import make_config

HERE = Path(__file__).resolve().parent
REPORT = json.loads((HERE / "report" / "report.json").read_text())["tasks"]["halfcheetah"]
SWEEP = json.loads((HERE / "sweep.json").read_text())
METHODS = ("cosil", "coadapt")


def rng(values, fmt: str = ".0f") -> str:
    return f"{format(min(values), fmt)} to {format(max(values), fmt)}"


def runs(method: str) -> list[dict]:
    return sorted((r for r in REPORT["runs"] if r["method"] == method), key=lambda r: r["seed"])


def budget() -> None:
    grid = SWEEP["grid"]
    overrides = {k: v for k, v in grid["overrides"].items() if k != "cache_dir"}
    config = make_config("halfcheetah", "cosil", grid["preset"], **overrides).to_dict()
    quick = make_config("halfcheetah", "cosil", grid["preset"]).to_dict()
    print("## budget and settings")
    differ = {k: (quick[k], config[k]) for k in config if quick[k] != config[k]}
    print("settings differing from the quick preset (quick -> study):", differ)
    print("bookkeeping only: cache_dir =", grid["overrides"].get("cache_dir"))
    keys = ("expert_episodes", "demos", "sail_pretrain_updates", "pop_updates", "pso_particles",
            "pso_iterations", "pso_boundary", "omega", "omega_opt", "alpha", "reward_norm_scale",
            "buffer_capacity", "max_episode_steps", "demo_update_every",
            "demo_candidates")  # fmt: skip
    print("quick preset as the study ran it:", {k: config[k] for k in keys if k in config})
    for r in REPORT["runs"]:
        eps = sorted({d["episodes"] for d in r["design_rows"]})
        steps = r["episodes"] * config["max_episode_steps"]
        print(f"{r['method']:8s} seed {r['seed']}: {r['designs']} designs x {eps} episodes = "
              f"{r['episodes']} episodes = {steps:,} env steps")  # fmt: skip


def wall_time() -> None:
    print("## wall time (sweep.json)")
    inv = SWEEP["invocations"][0]
    start, end = (dt.datetime.fromisoformat(inv[k]) for k in ("start", "end"))
    print(f"sweep {start:%H:%M:%S} to {end:%H:%M:%S}: {(end - start).seconds / 60:.1f} min")
    attempts = [a for p in SWEEP["prepare"].values() for a in p["attempts"]]
    first, last = min(a["start"] for a in attempts), max(a["end"] for a in attempts)
    print(f"prepare attempts from {first} to {last}")
    prep = [a["wall_time"] for a in attempts]
    print(f"prepare (expert + 5 bootstrap designs) per seed: {rng(prep, '.1f')} s "
          f"= {min(prep) / 60:.1f} to {max(prep) / 60:.1f} min")  # fmt: skip
    for method in METHODS:
        times = [a["wall_time"] for r in SWEEP["runs"].values() if r["method"] == method
                 for a in r["attempts"]]  # fmt: skip
        after = [sum(d["episodes"] for d in r["design_rows"] if d["phase"] != "bootstrap")
                 for r in runs(method)]  # fmt: skip
        per_ep = [t / n for t, n in zip(times, after, strict=True)]
        print(f"{method}: run {rng(times, '.1f')} s = {min(times) / 60:.1f} to "
              f"{max(times) / 60:.1f} min; {after[0]} episodes after the bootstrap, "
              f"{rng(per_ep, '.1f')} s per episode (two runs sharing 2 cores)")  # fmt: skip


def fmt(est: dict, f: str = ".0f") -> str:
    if est["low"] is None:
        return f"{est['value']:{f}} [n/a] (n={est['n']})"
    return f"{est['value']:{f}} [{est['low']:{f}}, {est['high']:{f}}] (n={est['n']})"


def unpaired() -> None:
    """The report's IQM and P(X > Y) as committed, and recomputed from the per-run scores with
    the report's seeded bootstrap (the committed intervals were drawn before rliable's
    resampling was seeded, so their ends may differ a little)."""
    iv = REPORT["score_intervals"]
    reps, seed = iv["reps"], iv["seed"]
    print(f"## unpaired ({reps} resamples, rliable): committed -> recomputed")
    for method in METHODS:
        e = iv["methods"][method]
        for kind in ("best", "final"):
            again = intervals.iqm(e[f"{kind}_per_run"], reps=reps, seed=seed)
            print(f"{method} {kind} per seed {[round(v) for v in e[f'{kind}_per_run']]}: IQM "
                  f"{fmt(e[f'{kind}_iqm'])} -> {fmt(again)}")  # fmt: skip
    for kind in ("best", "final"):
        again = intervals.probability_of_improvement(
            iv["methods"]["cosil"][f"{kind}_per_run"], iv["methods"]["coadapt"][f"{kind}_per_run"],
            reps=reps, seed=seed,
        )  # fmt: skip
        committed = iv["improvement"]["cosil"][kind]
        print(f"P(CoSIL > Coadapt), {kind}: {fmt(committed, '.3f')} -> {fmt(again, '.3f')}")


def as_run(row: dict) -> RunData:
    """The report's row of a run as a RunData holding only its designs (what pairing reads)."""
    designs = tuple(
        DesignRecord(d["design_id"], tuple(d["design"]), d["score"], d["score"], d["episodes"],
                     0, d["phase"], None)
        for d in row["design_rows"]
    )  # fmt: skip
    empty = np.zeros(0)
    return RunData(Path(row["run"]), {"method": row["method"], "seed": row["seed"]}, None,
                   empty.astype(np.int64), empty.astype(np.int64), empty, empty,
                   empty.astype(np.int64), empty.astype(bool), empty, designs, None)  # fmt: skip


def paired_stats() -> None:
    reps = REPORT["score_intervals"]["reps"]
    data = paired.paired_differences({m: [as_run(r) for r in runs(m)] for m in METHODS}, reps=reps)
    c = data["comparisons"]["cosil"]
    print(f"## paired by seed, CoSIL - Coadapt ({data['method']}, {reps} resamples, seed 0)")
    print(f"pairs n = {c['n']}, with identical bootstrap designs: {c['n_shared_bootstrap']}")
    for kind in ("best", "final"):
        diffs = [round(p[f"{kind}_difference"]) for p in c["pairs"]]
        est = c[kind]
        wins = sum(d > 0 for d in diffs)
        sign = stats.binomtest(wins, len(diffs), 0.5).pvalue
        print(f"{kind}: per seed {diffs}; mean {fmt(est['mean_difference'])}; paired "
              f"P(improvement) {fmt(est['probability_of_improvement'], '.2f')}; CoSIL higher "
              f"on {wins} of {len(diffs)} seeds, two-sided sign test p = {sign:.3f}")  # fmt: skip


def co_design() -> None:
    print("## bootstrap against optimised designs")
    rows = [r for m in METHODS for r in runs(m)]
    boot = [d["score"] for r in rows for d in r["design_rows"] if d["phase"] == "bootstrap"]
    opt = [d["score"] for r in rows for d in r["design_rows"] if d["phase"] != "bootstrap"]
    print(f"bootstrap design scores {rng(boot)}; optimised design scores {rng(opt)}")
    for m in METHODS:
        per = [[d["score"] for d in r["design_rows"] if d["phase"] != "bootstrap"] for r in runs(m)]
        print(f"{m}: optimised scores per seed {[[round(s) for s in p] for p in per]}")
    first = [c["difference"] for e in REPORT["design_drop"]["methods"].values()
             for p in e["per_run"] for c in p["changes"] if c["from"] == 4]  # fmt: skip
    print(f"first 5 on design 5 minus last 5 on bootstrap design 4, every run: {rng(first)}")


def design_drop() -> None:
    drop = REPORT["design_drop"]
    print(f"## design-change drop (k = {drop['k']}, report.json design_drop)")
    for m in METHODS:
        e = drop["methods"][m]
        between = [c["difference"] for p in e["per_run"] for c in p["changes"] if c["from"] != 4]
        print(f"{m}: between optimised designs {len(between)} changes, mean "
              f"{np.mean(between):.0f}; report's figure (all {e['n_changes']} changes, per run "
              f"then across seeds) {fmt(e['difference'])}")  # fmt: skip
        means = [p["mean_difference"] for p in e["per_run"]]
        again = intervals.mean_interval(means, reps=drop["reps"], seed=0)
        print(f"{m}: that mean recomputed with the seeded bootstrap {fmt(again)}")


def unit(design: list[float]) -> np.ndarray:
    box = REPORT["figures"]["design-params"]
    low, high = np.array(box["low"]), np.array(box["high"])
    return (np.array(design) - low) / (high - low)


def exploration() -> None:
    ex = REPORT["exploration"]
    print("## design exploration in the study (report.json exploration)")
    for m in METHODS:
        per = ex["methods"][m]["per_run"]
        print(f"{m}: distinct optimised designs per run {[p['distinct'] for p in per]}, "
              f"distinct of all {[p['distinct_all'] for p in per]}, on a bound "
              f"{[p['on_bound'] for p in per]}, mean pairwise distance "
              f"{np.mean([p['mean_pairwise_distance'] for p in per]):.2f}")  # fmt: skip
    opt = np.array([unit(d["design"]) for m in METHODS for r in runs(m)
                    for d in r["design_rows"] if d["phase"] != "bootstrap"])  # fmt: skip
    for i, name in enumerate(ex["names"]):
        print(f"  {name}: optimised designs at {rng(100 * opt[:, i])}% of the box")


def exploration_benchmark() -> None:
    text = (HERE / "design_exploration.jsonl").read_text()
    rows = [json.loads(line) for line in text.splitlines() if line.strip()]
    print(f"## PSO clip against periodic on each run's final critics ({len(rows)} runs)")
    for mode in ("clip", "periodic"):
        on = [r[mode]["parameters_on_a_bound"] for r in rows]
        distinct = [r[mode]["distinct_designs"] for r in rows]
        outside = [r[mode]["parameters_outside_trained_range"] for r in rows]
        gap = [r[mode]["chosen_value_mean"] - r[mode]["best_trained_value"] for r in rows]
        print(f"{mode}: on a bound {[f'{v:.0%}' for v in on]}; distinct designs {distinct}; "
              f"outside the trained range {rng([100 * v for v in outside])}%; surrogate at the "
              f"choice minus at the best trained design {rng(gap, '+.1f')}")  # fmt: skip


def bootstrap_two() -> None:
    print("## 2 against 5 bootstrap designs (Co-Adaptation, seeds 0-1)")
    for label, seeds in (("5", runs("coadapt")[:2]), ("2", None)):
        if seeds is None:
            seeds = [{"design_rows": [json.loads(line) for line in
                      (HERE / "bootstrap-2" / f"designs-seed{s}.jsonl").read_text().splitlines()]}
                     for s in (0, 1)]  # fmt: skip
        outside, nearest, on, scores = [], [], [], []
        for r in seeds:
            boot = np.array(
                [unit(d["design"]) for d in r["design_rows"] if d["phase"] == "bootstrap"]
            )
            for d in (d for d in r["design_rows"] if d["phase"] == "optimised"):
                u = unit(d["design"])
                outside.append(100 * ((u < boot.min(0) - 1e-6) | (u > boot.max(0) + 1e-6)).mean())
                nearest.append(np.min(np.linalg.norm(boot - u, axis=1)))
                on.append(((u <= 1e-6) | (u >= 1 - 1e-6)).sum())
                scores.append(d["score"])
        print(f"{label} bootstrap designs: outside the bootstrap range {rng(outside)}%, nearest "
              f"bootstrap design {rng(nearest, '.2f')}, parameters on a bound {sum(on)}, "
              f"optimised scores {rng(scores)}")  # fmt: skip


def values(method: str, column: str) -> np.ndarray:
    """The mean across seeds of a diagnostics column, by episode (NaN where unknown)."""
    mean = REPORT["figures"]["diagnostics"]["methods"][method]["columns"][column]["mean"]
    return np.array([np.nan if v is None else v for v in mean], dtype=float)


def series(method: str, column: str, first: int, last: int) -> float:
    """:func:`values` averaged over episodes ``first`` to ``last - 1``."""
    return float(np.nanmean(values(method, column)[first:last]))


def diagnostics() -> None:
    print("## diagnostics (designs' surrogate terms; per-episode means across seeds)")
    opt = [d for r in runs("cosil") for d in r["design_rows"] if d["phase"] != "bootstrap"]
    terms = [d["surrogate"] for d in opt]
    share = [100 * t["il_term"] / (t["rl_term"] + t["il_term"]) for t in terms]
    q_il = [t["il_term"] / t["omega_opt"] for t in terms]
    q_rl = [t["rl_term"] / (1 - t["omega_opt"]) for t in terms]
    omegas = sorted({t["omega_opt"] for t in terms})
    print(f"CoSIL optimised designs ({len(opt)}): omega_opt {omegas}; omega_opt Q_IL is "
          f"{rng(share, '.1f')}% of Eq. 14; at the chosen designs Q_IL {rng(q_il)}, "
          f"Q_RL {rng(q_rl)}")  # fmt: skip
    n, e = REPORT["runs"][0]["episodes"], 12
    boot = n - 4 * e
    for column in ("online_q_rl", "online_q_il", "il_return"):
        first, last = series("cosil", column, boot, boot + e), series("cosil", column, n - e, n)
        print(f"CoSIL {column}, mean across seeds: {first:.1f} on the first optimised design, "
              f"{last:.1f} on the last; per episode after the bootstrap "
              f"{rng(values('cosil', column)[boot:], '.1f')}")  # fmt: skip
    expert = [round(r["expert_demo_return_mean"]) for r in runs("cosil")]
    print(f"expert demonstrations' mean return per seed (expert.json): {expert}")
    for m in METHODS:
        entropy = series(m, "online_entropy", boot, n)
        print(f"{m}: policy entropy after the bootstrap, mean {entropy:.2f}")
    demo = values("cosil", "demo_return_mean")
    print(f"CoSIL demonstrations' mean return, mean across seeds: {demo[boot]:.0f} at the first "
          f"optimised episode, {demo[-1]:.0f} at the last")  # fmt: skip


def paths() -> None:
    text = (HERE / "report" / "report.json").read_text()
    absolute = sorted(set(re.findall(r'"(/[^"]*)"', text)))
    print("## absolute paths in report/report.json:", absolute or "none (run paths are relative)")


#: Measured inputs of the paper-size estimate, as the top-level README's benchmark section
#: gives them (this machine, 2 cores): seconds per 1000-step HalfCheetah episode at paper sizes
#: with one update a step (benchmarks/episode_time.py), env steps/s per robot with random
#: actions (benchmarks/envs.py) and one paper-size PSO step (benchmarks/pso_step.py).
EPISODE_S = {"cosil": 12.5, "coadapt": 6.1}
ENV_STEPS_PER_S = {"halfcheetah": 3411, "walker": 3061, "humanoid": 883, "go1": 844}
PSO_S = {"cosil": 47.0, "coadapt": 36.0}
PAPER_HOURS = {"halfcheetah": 72, "walker": 72, "humanoid": 72, "go1": 250}  # Sec. 4, App. F


def paper_cost() -> None:
    """Designs that the paper's per-run wall time holds at this machine's measured speeds.
    Per env step: the individual's update (the HalfCheetah episode time less its physics), as
    much again for the population updates (``pop_updates = 0``: as many as the individual
    made), and the robot's own physics; per design one PSO step."""
    print("## paper-size cost on this machine (72 h a run; Go1 about 250 h)")
    for robot, hours in PAPER_HOURS.items():
        cfg = make_config(robot, "cosil", "paper").to_dict()
        steps, per_design = cfg["max_episode_steps"], cfg["episodes_per_design"]
        physics = 1 / ENV_STEPS_PER_S[robot]
        line = []
        for method, seconds in EPISODE_S.items():
            update = seconds / 1000 - 1 / ENV_STEPS_PER_S["halfcheetah"]
            episode = steps * (2 * update + physics)
            design = per_design * episode + PSO_S[method]
            line.append(f"{method} {episode:.1f} s an episode, {design / 3600:.2f} h a design, "
                        f"{hours * 3600 / design:.0f} designs in {hours} h")  # fmt: skip
        print(f"{robot} ({per_design} x {steps}-step episodes a design): " + "; ".join(line))
        if robot == "halfcheetah":
            study = REPORT["runs"][0]["episodes"]
            held = {m: hours * 3600 / (steps * (2 * (t / 1000 - physics) + physics))
                    for m, t in EPISODE_S.items()}  # fmt: skip
            print(f"  this study's {study} episodes a run: "
                  + ", ".join(f"{100 * study / n:.1f}% of a 72 h {m} run's {n:,.0f} episodes"
                              for m, n in held.items()))  # fmt: skip
    runs = {robot: 4 * 4 for robot in PAPER_HOURS}  # 4 methods x 4 seeds
    total = sum(PAPER_HOURS[r] * n for r, n in runs.items())
    print(f"the 64-run study at the paper's wall time: {total:,} run-hours of a 2-core node")


def main() -> None:
    parts = (paths, budget, wall_time, unpaired, paired_stats, co_design, design_drop,
             exploration, exploration_benchmark, bootstrap_two, diagnostics,
             paper_cost)  # fmt: skip
    for part in parts:
        part()
        print()


if __name__ == "__main__":
    main()
