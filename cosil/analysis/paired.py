"""Paired comparisons across seeds: a method's runs against a reference method's runs of the
same seed, difference by difference, beside the unpaired IQM of :mod:`~cosil.analysis.summary`.

* **Pairs.** A run of the method and one of the reference (default Co-Adaptation) are a pair
  when they have the same seed (the task fixes the robot) and identical bootstrap designs:
  the same design vectors (within :data:`DESIGN_TOL`) with the same scores, which is what
  a shared bootstrap (``share_bootstrap``, on by default) gives, since both runs then start
  from one bit-identical agent. Runs of one seed whose bootstrap rows differ (or that have
  none) are paired on seed, robot and budget (``bootstrap_designs``, ``designs``) only, and
  a note says so; with another budget they are not paired. A seed with several runs of one
  method is left out, with a note.
* **Per seed:** the difference (method - reference) of the best, the mean over the optimised
  designs and the final design score (:func:`~cosil.analysis.summary.run_scores`; the best
  counts bootstrap designs unless ``include_bootstrap`` is off). Their mean
  has a 95% percentile-bootstrap CI over seeds (rliable, :func:`intervals.mean_interval`).
  The **paired probability of improvement** is the fraction of pairs where the method
  scores higher (ties count half), with its CI from the same bootstrap over seeds.
* **Per design**, for pairs that trained the same designs after the bootstrap (a run made
  with ``--design-sequence`` replaying the other's): the score difference at each design
  index, and their mean with a 95% CI from resampling seeds (clusters), not designs
  (:func:`intervals.clustered_mean`).

With fewer than two pairs (or replaying seeds) nothing is estimated and a note says so.
Everything is a JSON-able dict; ``n`` is always the number of pairs it rests on.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cosil.analysis import intervals
from cosil.analysis.results import DesignRecord, RunData
from cosil.analysis.style import method_color, method_label, ordered_methods
from cosil.analysis.summary import BASELINE, KINDS, run_scores

__all__ = ["DESIGN_TOL", "Pair", "pair_runs", "paired_differences", "per_design", "same_designs"]

DESIGN_TOL = 1e-9  #: largest element-wise difference of two design vectors called the same
METHOD = "percentile bootstrap over seeds"


@dataclasses.dataclass(frozen=True)
class Pair:
    """A run of the method and a run of the reference with the same seed."""

    seed: int | None
    run: RunData
    reference: RunData
    shared_bootstrap: bool  #: identical bootstrap rows; else paired on seed, robot and budget


def same_designs(a: Sequence[DesignRecord], b: Sequence[DesignRecord]) -> bool:
    """Equally many designs, each vector equal to the other's within :data:`DESIGN_TOL`."""
    return len(a) == len(b) and all(
        len(x.design) == len(y.design)
        and np.max(np.abs(np.subtract(x.design, y.design)), initial=0.0) <= DESIGN_TOL
        for x, y in zip(a, b, strict=True)
    )


def _bootstrap(run: RunData) -> list[DesignRecord]:
    return [d for d in run.designs if d.phase == "bootstrap"]


def _after_bootstrap(run: RunData) -> list[DesignRecord]:
    return [d for d in run.designs if d.phase != "bootstrap"]


def _same_bootstrap(a: RunData, b: RunData) -> bool:
    ba, bb = _bootstrap(a), _bootstrap(b)
    scores = all(
        math.isclose(x.score, y.score, rel_tol=1e-9, abs_tol=1e-9)
        for x, y in zip(ba, bb, strict=False)
    )
    return bool(ba) and same_designs(ba, bb) and scores


def _budget(run: RunData) -> tuple[Any, Any]:
    return run.config.get("bootstrap_designs"), run.config.get("designs")


def _by_seed(runs: Sequence[RunData], notes: list[str], who: str) -> dict[int, RunData]:
    seeds: dict[int, list[RunData]] = {}
    for r in runs:
        if r.seed is not None:
            seeds.setdefault(r.seed, []).append(r)
    for seed, rs in sorted(seeds.items()):
        if len(rs) > 1:
            notes.append(f"seed {seed}: {len(rs)} runs of {who}, so this seed is not paired")
    return {s: rs[0] for s, rs in seeds.items() if len(rs) == 1}


def pair_runs(
    runs: Sequence[RunData], references: Sequence[RunData]
) -> tuple[list[Pair], list[str]]:
    """The pairs of ``runs`` with ``references`` (see the module docstring) and notes."""
    notes: list[str] = []
    mine = _by_seed([r for r in runs if r.designs], notes, "the method")
    theirs = _by_seed([r for r in references if r.designs], notes, "the reference")
    pairs, loose, unpaired = [], [], []
    for seed in sorted(set(mine) & set(theirs)):
        a, b = mine[seed], theirs[seed]
        shared = _same_bootstrap(a, b)
        if not shared and _budget(a) != _budget(b):
            unpaired.append(seed)
            continue
        pairs.append(Pair(seed, a, b, shared))
        if not shared:
            loose.append(seed)
    if loose:
        notes.append(
            f"seeds {loose}: bootstrap designs differ or are absent; paired on seed, robot "
            "and budget only"
        )
    if unpaired:
        notes.append(f"seeds {unpaired}: other bootstrap and other budget, so not paired")
    return pairs, notes


def _pair_row(p: Pair, include_bootstrap: bool) -> dict[str, Any]:
    row: dict[str, Any] = {
        "seed": p.seed,
        "run": str(p.run.path),
        "reference_run": str(p.reference.path),
        "shared_bootstrap": p.shared_bootstrap,
    }
    mine, theirs = run_scores(p.run, include_bootstrap), run_scores(p.reference, include_bootstrap)
    for kind in KINDS:
        a, b = mine[kind], theirs[kind]
        diff = None if a is None or b is None else a - b
        row |= {kind: a, f"{kind}_reference": b, f"{kind}_difference": diff}
    return row


def _wins(diffs: Sequence[float]) -> list[float]:
    """1 where the method scored higher, 0.5 on a tie, 0 where lower."""
    return [1.0 if d > 0 else 0.5 if d == 0 else 0.0 for d in diffs]


def _estimates(rows: Sequence[Mapping[str, Any]], kind: str, reps: int, seed: int) -> dict:
    diffs = [d for r in rows if (d := r[f"{kind}_difference"]) is not None]
    return {
        "mean_difference": intervals.mean_interval(diffs, reps=reps, seed=seed),
        "probability_of_improvement": intervals.mean_interval(_wins(diffs), reps=reps, seed=seed),
    }


def per_design(pairs: Sequence[Pair], reps: int, seed: int) -> dict[str, Any]:
    """Score differences by design index for the pairs that trained the same designs after
    the bootstrap (up to the shorter run), and their mean with a CI clustered by seed."""
    replayed = []
    for p in pairs:
        a, b = _after_bootstrap(p.run), _after_bootstrap(p.reference)
        n = min(len(a), len(b))
        if n and same_designs(a[:n], b[:n]):
            replayed.append(
                (p.seed, [x.score - y.score for x, y in zip(a[:n], b[:n], strict=True)])
            )
    by_index = []
    for i in range(max((len(d) for _, d in replayed), default=0)):
        values = [(s, d[i]) for s, d in replayed if i < len(d)]
        by_index.append(
            {
                "index": i,
                "n": len(values),
                "seeds": [s for s, _ in values],
                "difference": [v for _, v in values],
                "mean": float(np.mean([v for _, v in values])),
            }
        )
    mean = intervals.clustered_mean([d for _, d in replayed], reps=reps, seed=seed)
    note = None
    if len(replayed) < 2:
        note = f"{len(replayed)} pair(s) replay the same designs: fewer than 2, no interval"
    per_seed = [{"seed": s, "difference": d} for s, d in replayed]
    return {"n": len(replayed), "per_seed": per_seed, "by_index": by_index, "mean": mean,
            "note": note}  # fmt: skip


def _comparison(
    runs: Sequence[RunData], refs: Sequence[RunData], include_bootstrap: bool, reps: int, seed: int
) -> dict[str, Any]:
    pairs, notes = pair_runs(runs, refs)
    rows = [_pair_row(p, include_bootstrap) for p in pairs]
    entry: dict[str, Any] = {
        "n": len(rows),
        "n_shared_bootstrap": sum(p.shared_bootstrap for p in pairs),
        "pairs": rows,
        **dict.fromkeys(KINDS),
    }
    if len(rows) < 2:
        notes.append(f"{len(rows)} pair(s): fewer than 2, so no mean, interval or probability")
    else:
        entry |= {k: _estimates(rows, k, reps, seed) for k in KINDS}
    entry["per_design"] = per_design(pairs, reps, seed)
    entry["notes"] = notes
    return entry


def paired_differences(
    runs_by_method: Mapping[str, Sequence[RunData]],
    *,
    reference: str = BASELINE,
    include_bootstrap: bool = True,
    reps: int = intervals.DEFAULT_REPS,
    seed: int = 0,
) -> dict[str, Any]:
    """Per method but ``reference``: its pairs with the reference and their statistics."""
    out: dict[str, Any] = {
        "reference": reference,
        "method": METHOD,
        "reps": reps,
        "confidence": intervals.CONFIDENCE,
        "seed": seed,
        "include_bootstrap": include_bootstrap,
        "comparisons": {},
        "notes": [],
    }
    refs = runs_by_method.get(reference)
    if not refs:
        here = ", ".join(ordered_methods(list(runs_by_method)))
        out["notes"].append(
            f"no run of the reference {method_label(reference)} here, so no paired comparison "
            f"(here: {here})"
        )
        return out
    for method in ordered_methods(list(runs_by_method)):
        if method != reference:
            entry = _comparison(runs_by_method[method], refs, include_bootstrap, reps, seed)
            out["comparisons"][method] = {"color": method_color(method), **entry}
    return out
