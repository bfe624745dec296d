"""Why PSO picks the designs it does: clip against periodic bounds on a run's final critics.

For each run directory (or sweep directory) given, the run is restored from its newest
checkpoint, and the design step (Eq. 14 over start states from R0, PSO) is repeated ``--keys``
times with each boundary mode on the same population critics. Printed as JSON per run and mode:
how many parameters of the chosen designs sit exactly on a bound, how many distinct designs
the repeats found and their spread in the unit box, and how far the critic extrapolates: the
distance of each chosen design to the nearest design the run trained (unit box), the share of
its parameters outside the trained designs' range, and its surrogate value against the best
trained design's.

    python benchmarks/design_exploration.py SWEEP_OR_RUN_DIR [...] --keys 8
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from cosil.analysis.discovery import discover_runs
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.loop import CoDesignRun
from cosil.runs.chunks import ChunkedArrayStore
from cosil.runs.rundir import RunDir
from cosil.runs.session import usable_checkpoint
from cosil.runs.state import restore_run

TOL = 1e-6  # of the box width: "on a bound", "the same design"


def restored(path: Path) -> CoDesignRun:
    config = CoDesignConfig.from_dict(RunDir.open(path).config)
    checkpoint, _ = usable_checkpoint(path, config.schedule.buffer_capacity)
    if checkpoint is None:
        raise SystemExit(f"{path}: no usable checkpoint")
    run = CoDesignRun(config, None)
    manifest = checkpoint.meta["p_manifest"]
    store = ChunkedArrayStore(path / "buffers" / "P", manifest)
    n = manifest["n_rows"]
    restore_run(run, checkpoint.state, store.load(n, start=n - min(n, run.P.capacity)))
    return run


def unit(designs: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return (np.asarray(designs, np.float64) - low) / (high - low)


def mode_summary(run: CoDesignRun, mode: str, keys: int, trained: np.ndarray) -> dict:
    run.config = run.config.replace(pso_boundary=mode)
    low, high = run.env.design_space.low, run.env.design_space.high
    chosen, values = [], []
    for _ in range(keys):
        design, _phase, summary, _split = run.optimise_design()
        chosen.append(design)
        values.append(summary["value"])
    u, t = unit(np.array(chosen), low, high), unit(trained, low, high)
    on_bound = (u <= TOL) | (u >= 1 - TOL)
    distinct = len({tuple(np.round(row / TOL).astype(np.int64)) for row in u})
    pairs = [np.linalg.norm(a - b) for i, a in enumerate(u) for b in u[i + 1 :]]
    nearest = [float(np.min(np.linalg.norm(t - row, axis=1))) for row in u]
    outside = (u < t.min(axis=0) - TOL) | (u > t.max(axis=0) + TOL)
    trained_values = np.asarray(run.surrogate()(trained.astype(np.float32)), np.float64)
    return {
        "parameters_on_a_bound": float(on_bound.mean()),
        "designs_with_every_parameter_on_a_bound": float(on_bound.all(axis=1).mean()),
        "distinct_designs": distinct,
        "mean_pairwise_distance": float(np.mean(pairs)) if pairs else 0.0,
        "nearest_trained_distance": float(np.mean(nearest)),
        "parameters_outside_trained_range": float(outside.mean()),
        "chosen_value_mean": float(np.mean(values)),
        "best_trained_value": float(trained_values.max()),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+")
    ap.add_argument("--keys", type=int, default=8, help="PSO repeats per mode (default 8)")
    args = ap.parse_args(argv)
    for path in discover_runs(args.dirs):
        run = restored(path)
        trained = np.array([d.design for d in run.designs])
        out = {"run": path.name, "method": run.config.method, "trained_designs": len(trained)}
        for mode in ("clip", "periodic"):
            out[mode] = mode_summary(run, mode, args.keys, trained)
        print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
