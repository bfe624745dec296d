"""Recompute every number the study's README quotes from the run files committed beside it
(``runs/VARIANT/walker-METHOD-seedS``: each run's config, designs and metrics).

    python docs/results/walker-design-search/recompute.py

Per run, over its optimised designs (those after the five shared bootstrap designs): the best,
the mean and the final design's score (``designs.jsonl``'s ``score``: the mean return of the
design's best 20% of episodes, the paper's score); the surrogate's rank correlation with the
realised scores at each design choice (``surrogate_rank_corr``); the designs' diversity (mean
pairwise distance, each parameter as a fraction of its box) and the share of their parameters
within 2% of a bound. Paired differences are within a seed (the variants of a seed share the
expert and the bootstrap designs), with the 95% percentile-bootstrap interval over seeds that
``cosil report`` gives them (rliable, 2000 resamples, seed 0). Only seeds every compared variant has
finished are paired; a variant not committed yet is said to be missing, not guessed.
"""

from __future__ import annotations

import json
from itertools import combinations
from pathlib import Path

import numpy as np

from cosil.analysis import intervals

HERE = Path(__file__).resolve().parent
VARIANTS = {
    "coadapt": "Co-Adaptation",
    "random": "random designs",
    "cosil": "CoSIL",
    "cosil-qrl": "CoSIL, designs by Q_RL alone",
}
#: The reward-scale screen: Co-Adaptation with the authors' reward scale, to its first design
#: choice and that design's training (``--reward-scale authors --designs 1``).
SCREEN = {"coadapt-authors": "Co-Adaptation, the authors' reward scale"}
LABELS = VARIANTS | SCREEN
PAIRS = (
    ("coadapt", "random"),
    ("cosil", "random"),
    ("cosil", "coadapt"),
    ("cosil", "cosil-qrl"),
)
SCORES = ("best", "mean", "final")
NEAR_BOUND = 0.02  # of the parameter's range


def read_run(folder: Path) -> dict:
    config = json.loads((folder / "config.json").read_text())
    flat = config.get("flat", config)
    records = [json.loads(line) for line in (folder / "designs.jsonl").read_text().splitlines()]
    opt = [r for r in records if r["phase"] != "bootstrap"]
    boot = [r for r in records if r["phase"] == "bootstrap"]
    return {"config": flat, "seed": int(flat["seed"]), "optimised": opt, "bootstrap": boot}


def runs(where: dict[str, tuple[Path, str]]) -> dict[str, dict[int, dict]]:
    """Per variant, its finished runs by seed: ``where`` gives each its folder and pattern."""
    out: dict[str, dict[int, dict]] = {}
    for variant, (folder, pattern) in where.items():
        for path in sorted(folder.glob(pattern)):
            run = read_run(path)
            out.setdefault(variant, {})[run["seed"]] = run
    return out


#: This study's runs, and the committed Walker study's (cosil 0.5, the ``swapped`` rule).
THIS_STUDY = {v: (HERE / "runs" / v, "walker-*") for v in (*VARIANTS, *SCREEN)}
SWAPPED_STUDY = {
    m: (HERE.parent / "walker-cosil-coadapt" / "runs" / "main", f"walker-{m}-seed*")
    for m in ("coadapt", "cosil")
}


def scores(run: dict) -> dict[str, float]:
    s = [r["score"] for r in run["optimised"]]
    return {"best": max(s), "mean": float(np.mean(s)), "final": s[-1]}


def box(run: dict) -> tuple[np.ndarray, np.ndarray]:
    stock = np.array([0.4, 0.45, 0.5, 0.2])  # Walker's stock design (cosil.envs.walker)
    low, high = run["config"].get("design_bounds", (0.2, 2.0))  # the paper's box
    return low * stock, high * stock


def diversity(run: dict) -> tuple[float, float]:
    """Mean pairwise distance of the optimised designs (box fractions), share near a bound."""
    low, high = box(run)
    x = (np.array([r["design"] for r in run["optimised"]]) - low) / (high - low)
    dist = [np.linalg.norm(a - b) for a, b in combinations(x, 2)]
    near = np.minimum(x, 1 - x) <= NEAR_BOUND
    return float(np.mean(dist)), float(near.mean())


def rank_corrs(run: dict) -> list[float]:
    values = [(r.get("surrogate") or {}).get("surrogate_rank_corr") for r in run["optimised"]]
    return [v for v in values if v is not None]


def interval(diffs: list[float], digits: int = 0) -> str:
    """The mean of ``diffs`` with the report's 95% interval (rliable's percentile bootstrap,
    2000 resamples, seed 0: :func:`cosil.analysis.intervals.mean_interval`)."""
    mean, f = float(np.mean(diffs)), f"+.{digits}f"
    if len(diffs) < 2 or np.ptp(diffs) == 0:
        return f"{mean:{f}} [no interval] (n={len(diffs)})"
    est = intervals.mean_interval(diffs)
    return f"{mean:{f}} [{est['low']:{f}}, {est['high']:{f}}] (n={len(diffs)})"


def per_variant(all_runs: dict[str, dict[int, dict]], variants=tuple(VARIANTS)) -> None:
    print("## per variant (optimised designs; per seed)")
    for variant in variants:
        label, seeds = LABELS[variant], all_runs.get(variant, {})
        if not seeds:
            print(f"{label}: missing (no finished run committed)")
            continue
        print(f"### {label} ({variant}), seeds {sorted(seeds)}")
        for key in SCORES:
            values = [scores(seeds[s])[key] for s in sorted(seeds)]
            print(f"{key}: {', '.join(f'{v:.0f}' for v in values)}; mean {np.mean(values):.0f}")
        div = [diversity(seeds[s]) for s in sorted(seeds)]
        print(
            f"diversity (mean pairwise distance, box fractions): "
            f"{', '.join(f'{d:.2f}' for d, _ in div)}; mean {np.mean([d for d, _ in div]):.2f}"
        )
        print(
            f"share of parameters within {NEAR_BOUND:.0%} of a bound: "
            f"{', '.join(f'{n:.2f}' for _, n in div)}; mean {np.mean([n for _, n in div]):.2f}"
        )
        corrs = [rank_corrs(seeds[s]) for s in sorted(seeds)]
        means = [float(np.mean(c)) for c in corrs if c]
        pooled = [v for c in corrs for v in c]
        print(
            f"surrogate_rank_corr, mean per seed: {', '.join(f'{m:+.2f}' for m in means)}; "
            f"their mean {interval(means, 2)} over seeds; "
            f"over all design choices {np.mean(pooled):+.2f} (n={len(pooled)})"
            if pooled
            else "surrogate_rank_corr: none recorded"
        )


def paired(all_runs: dict[str, dict[int, dict]], pairs=PAIRS) -> None:
    print("## paired differences (first minus second, within a seed)")
    for a, b in pairs:
        seeds = sorted(set(all_runs.get(a, {})) & set(all_runs.get(b, {})))
        if not seeds:
            print(f"{LABELS[a]} - {LABELS[b]}: no seed has both yet")
            continue
        print(f"### {LABELS[a]} - {LABELS[b]}, seeds {seeds}")
        for key in SCORES:
            diffs = [scores(all_runs[a][s])[key] - scores(all_runs[b][s])[key] for s in seeds]
            wins = sum(d > 0 for d in diffs)
            print(
                f"{key}: per seed {', '.join(f'{d:+.0f}' for d in diffs)}; "
                f"mean {interval(diffs)}; first higher on {wins} of {len(diffs)}"
            )


def first_choice(run: dict) -> dict[str, float]:
    """The first design choice: the surrogate's rank correlation over the five bootstrap
    designs, the chosen design's score, and the bootstrap designs' mean score."""
    first = run["optimised"][0]
    return {
        "rank corr": first["surrogate"]["surrogate_rank_corr"],
        "first design": first["score"],
        "bootstrap mean": float(np.mean([r["score"] for r in run["bootstrap"]])),
    }


def reward_scale_screen(all_runs: dict[str, dict[int, dict]]) -> None:
    """The authors' reward scale against the paper's at Co-Adaptation's first design choice,
    by seed. Not the same bootstrap designs throughout: cosil 0.6 drew designs from the
    learning stream, so a seed's bootstrap designs part once training differs (said per seed)."""
    print("## reward-scale screen: Co-Adaptation's first design choice, authors' minus paper's")
    authors, paper = all_runs.get("coadapt-authors", {}), all_runs.get("coadapt", {})
    seeds = sorted(set(authors) & set(paper))
    if not seeds:
        print("no seed finished yet")
        return
    same = [shared_bootstrap(authors[s], paper[s]) for s in seeds]
    print(f"seeds {seeds}; bootstrap designs the same in both (of 5): {same}")
    for arm, label in ((authors, "authors"), (paper, "paper")):
        corrs = [first_choice(arm[s])["rank corr"] for s in seeds]
        print(
            f"rank corr, {label}: mean {np.mean(corrs):+.2f}, p under chance {chance_p(corrs):.2f}"
        )
    for key, digits in (("rank corr", 2), ("first design", 0), ("bootstrap mean", 0)):
        a = [first_choice(authors[s])[key] for s in seeds]
        p = [first_choice(paper[s])[key] for s in seeds]
        d = [x - y for x, y in zip(a, p, strict=True)]
        print(
            f"{key}: authors {listed(a, digits)}, mean {interval(a, digits)}; paper "
            f"{listed(p, digits)}, mean {interval(p, digits)}; difference {interval(d, digits)}; "
            f"authors higher on {sum(x > 0 for x in d)} of {len(d)}"
        )


def chance_p(corrs: list[float], n: int = 5, draws: int = 100_000) -> float:
    """Two-sided p of the mean of ``corrs`` under chance: each a Spearman correlation of ``n``
    designs ranked at random (no ties), the mean over as many runs (Monte Carlo, seed 0)."""
    rng = np.random.default_rng(0)
    ranks = np.argsort(rng.random((draws, len(corrs), n)), axis=-1)
    d2 = ((ranks - np.arange(n)) ** 2).sum(-1)
    means = (1 - 6 * d2 / (n * (n * n - 1))).mean(-1)
    return float(np.mean(np.abs(means) >= abs(np.mean(corrs)) - 1e-12))


def shared_bootstrap(a: dict, b: dict) -> int:
    """How many of two runs' bootstrap designs are the same, in order from the first."""
    pairs = zip(a["bootstrap"], b["bootstrap"], strict=True)
    return next((i for i, (x, y) in enumerate(pairs) if x["design"] != y["design"]), 5)


def listed(values: list[float], digits: int) -> str:
    return ", ".join(f"{v:+.{digits}f}" for v in values)


if __name__ == "__main__":
    print("# this study: surrogate_states = candidate")
    found = runs(THIS_STUDY)
    per_variant(found)
    paired(found)
    reward_scale_screen(found)
    # the screen's runs, extended to five optimised designs where they finished
    extended = {
        s: r for s, r in found.get("coadapt-authors", {}).items() if len(r["optimised"]) == 5
    }
    if extended:
        screen = {"coadapt": found.get("coadapt", {}), "coadapt-authors": extended}
        per_variant(screen, tuple(SCREEN))
        paired(screen, [("coadapt-authors", "coadapt")])
    print("\n# the committed Walker study (walker-cosil-coadapt): surrogate_states = swapped")
    before = runs(SWAPPED_STUDY)
    per_variant(before, tuple(SWAPPED_STUDY))
    paired(before, [("cosil", "coadapt")])
