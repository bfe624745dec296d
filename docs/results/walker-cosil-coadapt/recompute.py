"""Recompute every number the study's README quotes from the run files committed beside it
(``runs/main``, ``runs/ablation``, ``runs/replay``: each run's config, metrics and designs).

    python docs/results/walker-cosil-coadapt/recompute.py

Scores are ``cosil report``'s (:mod:`cosil.analysis.results` recomputes each design's score
from ``metrics.csv``). The paired statistics are :func:`cosil.analysis.paired.paired_differences`
with the report's defaults (2000 resamples, seed 0), on the optimised designs (the study's
rule) and, beside them, with the shared bootstrap designs included. A part of the study not
committed yet is said to be missing, not guessed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy import stats

from cosil.analysis import intervals, paired
from cosil.analysis.discovery import discover_runs
from cosil.analysis.results import RunData, load_run

HERE = Path(__file__).resolve().parent
PAPER_EPISODES_PER_DESIGN = 200  # the paper's Walker budget (Appendix C)


def load(part: str) -> list[RunData]:
    folder = HERE / "runs" / part
    if not folder.is_dir():
        return []
    try:
        return [load_run(p) for p in discover_runs([folder])]
    except ValueError:  # the folder holds no finished run yet (only the sweep's record)
        return []


def by_method(runs: list[RunData]) -> dict[str, list[RunData]]:
    out: dict[str, list[RunData]] = {}
    for r in sorted(runs, key=lambda r: (r.method, r.seed)):
        out.setdefault(r.method, []).append(r)
    return out


def fmt(est: dict, f: str = ".0f") -> str:
    if est is None or est.get("value") is None:
        return "n/a"
    if est.get("low") is None:
        return f"{est['value']:{f}} [no interval] (n={est['n']})"
    return f"{est['value']:{f}} [{est['low']:{f}}, {est['high']:{f}}] (n={est['n']})"


def optimised(run: RunData) -> list[float]:
    return [d.score for d in run.designs if d.phase != "bootstrap"]


def budget(runs: list[RunData]) -> None:
    print("## budget")
    c = runs[0].config
    per, n_opt, n_boot = c["episodes_per_design"], c["designs"], c["bootstrap_designs"]
    print(f"{n_boot} bootstrap + {n_opt} optimised designs x {per} episodes per design "
          f"({per / PAPER_EPISODES_PER_DESIGN:.0%} of the paper's {PAPER_EPISODES_PER_DESIGN}); "
          f"at most {c['max_episode_steps']} steps an episode")  # fmt: skip
    times = sweep_times()
    for r in runs:
        steps = int(r.episode_length.sum())
        name = r.path.name
        if name in times:
            wall, n = times[name]
            source = f"over {n} attempt(s) (sweep.json)"
        else:  # a replay run (no sweep, one go): its start (meta.json) to its last episode;
            # its bootstrap rows were copied from the shared run and keep that run's times
            wall = float(r.wall_time.max()) - r.start_time if r.start_time else float("nan")
            source = "(meta.json start to the last episode, one attempt)"
        print(
            f"{name}: {r.n_episodes} episodes, {steps:,} env steps, "
            f"{wall / 3600:.1f} h of training {source}"
        )


def sweep_times() -> dict[str, tuple[float, int]]:
    """Run name -> (seconds its attempts ran, attempts), from the sweeps' records."""
    out = {}
    for part in ("main", "ablation"):
        path = HERE / "runs" / part / "sweep.json"
        if path.is_file():
            for name, run in json.loads(path.read_text())["runs"].items():
                attempts = [a.get("wall_time", 0.0) for a in run["attempts"]]
                out[name] = (sum(attempts), len(attempts))
    return out


def scores(methods: dict[str, list[RunData]]) -> None:
    print("## per-seed scores (best and final optimised design)")
    for m, runs in methods.items():
        best = [round(max(optimised(r))) for r in runs]
        final = [round(optimised(r)[-1]) for r in runs]
        boot = [round(max(d.score for d in r.designs if d.phase == "bootstrap")) for r in runs]
        print(f"{m}: seeds {[r.seed for r in runs]}; best {best}; final {final}; "
              f"best bootstrap design {boot}")  # fmt: skip
        for kind, values in (("best", best), ("final", final)):
            print(f"  {kind} IQM (unpaired, rliable) {fmt(intervals.iqm(values))}")


def paired_stats(methods: dict[str, list[RunData]], label: str, reference: str = "coadapt") -> None:
    for include in (False, True):
        data = paired.paired_differences(methods, reference=reference, include_bootstrap=include)
        what = "bootstrap designs included" if include else "optimised designs (the rule)"
        print(f"## {label}: paired by seed, minus {reference}, {what}")
        for m, c in data["comparisons"].items():
            if c["best"] is None:
                print(f"{m}: {c['n']} pair(s), no estimate; {c['notes']}")
                continue
            for kind in ("best", "final"):
                diffs = [round(p[f"{kind}_difference"]) for p in c["pairs"]]
                wins = sum(d > 0 for d in diffs)
                sign = stats.binomtest(wins, len(diffs), 0.5).pvalue
                est = c[kind]
                print(f"{m} {kind}: per seed {diffs}; mean {fmt(est['mean_difference'])}; "
                      f"P(improvement) {fmt(est['probability_of_improvement'], '.2f')}; higher "
                      f"on {wins} of {len(diffs)}, sign test p = {sign:.3f}")  # fmt: skip


def replay(main: dict[str, list[RunData]], runs: list[RunData]) -> None:
    """Each replay run against the main run whose designs it trained: the per-design paired
    difference is learning alone; against the main comparison it splits the gain."""
    print("## controlled protocol (design sequences replayed)")
    if not runs:
        print("not committed yet")
        return
    replays = by_method(runs)
    # Always CoSIL's learning minus Co-Adaptation's, on the designs one of them chose.
    for chooser, cosil_runs, coadapt_runs in (
        ("coadapt", replays.get("cosil", []), main.get("coadapt", [])),
        ("cosil", main.get("cosil", []), replays.get("coadapt", [])),
    ):
        pairs, notes = paired.pair_runs(cosil_runs, coadapt_runs)
        d = paired.per_design(pairs, intervals.DEFAULT_REPS, 0)
        per_seed = {s["seed"]: [round(v) for v in s["difference"]] for s in d["per_seed"]}
        seeds = d["mean"].get("n_clusters", 0)
        print(f"on {chooser}'s designs, CoSIL's learning minus Co-Adaptation's, per seed and "
              f"design: {per_seed}; mean {fmt(d['mean'])}, n designs from {seeds} seeds (the "
              f"interval resamples seeds) {notes or ''}")  # fmt: skip


def decomposition(main: dict[str, list[RunData]], runs: list[RunData]) -> None:
    """Per seed, the main gap (CoSIL's score - Co-Adaptation's) split by the replays, two ways:
    gap = (CoSIL's designs under CoSIL - Co-Adaptation's designs under CoSIL) [design choice]
        + (Co-Adaptation's designs under CoSIL - under Co-Adaptation) [learning], and
    gap = (CoSIL's designs under CoSIL - under Co-Adaptation) [learning]
        + (CoSIL's designs under Co-Adaptation - Co-Adaptation's designs under it) [design]."""
    runs_of = {("own", r.method, r.seed): r for m in main.values() for r in m}
    runs_of |= {("replay", r.method, r.seed): r for r in runs}
    terms = {  # name: (plus, minus), each (own or replay, the learner)
        "gap": (("own", "cosil"), ("own", "coadapt")),
        "design choice, CoSIL learning": (("own", "cosil"), ("replay", "cosil")),
        "learning, on Co-Adaptation's designs": (("replay", "cosil"), ("own", "coadapt")),
        "learning, on CoSIL's designs": (("own", "cosil"), ("replay", "coadapt")),
        "design choice, Co-Adaptation learning": (("replay", "coadapt"), ("own", "coadapt")),
    }
    seeds = sorted({r.seed for r in runs})
    for kind, pick in (("best", max), ("final", lambda xs: xs[-1])):
        print(f"## the main gap split by the replays, {kind} optimised design")
        for name, (plus, minus) in terms.items():
            values = [
                pick(optimised(runs_of[(*plus, s)])) - pick(optimised(runs_of[(*minus, s)]))
                for s in seeds
                if (*plus, s) in runs_of and (*minus, s) in runs_of
            ]
            if values:
                mean = fmt(intervals.mean_interval(values)) if len(values) > 1 else "n/a"
                print(f"{name}: per seed {[round(v) for v in values]}; mean {mean}")


def main() -> None:
    runs = load("main")
    if not runs:
        raise SystemExit("no committed runs under runs/main")
    methods = by_method(runs)
    ablation, replayed = load("ablation"), load("replay")
    budget(runs + ablation + replayed)
    scores(methods)
    paired_stats(methods, "main comparison")
    print("## Fig. 2 ablation")
    if ablation:
        seeds = {r.seed for r in ablation}
        both = by_method(ablation + [r for r in runs if r.seed in seeds])
        scores(both)
        paired_stats(both, "ablation seeds")
        # Fig. 2's CoSIL > CoSIL (no update): the demonstration update's own effect
        paired_stats(
            {m: both[m] for m in ("cosil", "cosil-no-update") if m in both},
            "demonstration update",
            reference="cosil-no-update",
        )
    else:
        print("not committed yet")
    replay(methods, replayed)
    if replayed:
        decomposition(methods, replayed)
    sweep = HERE / "runs" / "main" / "sweep.json"
    if sweep.is_file():
        data = json.loads(sweep.read_text())
        attempts = [a for p in data["prepare"].values() for a in p["attempts"]]
        prep = [a["wall_time"] for a in attempts if a.get("outcome") == "completed"]
        print(f"## shared preparation (expert + bootstrap) per seed: "
              f"{np.round(np.array(prep) / 60).astype(int).tolist()} min")  # fmt: skip


if __name__ == "__main__":
    main()
