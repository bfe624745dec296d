"""``cosil sweep``: a grid of runs (robots x methods x seeds) launched, watched and finished with
one command, on this machine or on a Ray cluster.

Layout of a sweep directory::

    <DIR>/
      <robot>-<method>-seed<N>/   one run directory per grid point (see cosil.runs.rundir)
      sweep.json                  the manifest: grid, every attempt of every run and its outcome
      summary.csv, summary.json   the last summary table (state, best score, wall time per run)
      .cache/                     what runs share (expert demonstrations), computed once
      .sweep/logs/                each job's console output, one file per attempt
      .sweep/lock                 held by the sweep process working on DIR

Rerunning the same command continues the sweep: completed runs are skipped, interrupted ones
resume from their newest checkpoint, failed ones are retried until they have failed
``1 + retries`` times. Before any run starts, :func:`cosil.runs.lifecycle.prepare_shared` is
called once per (robot, seed) group, as a job of its own, so the expert of a group is trained
once and the runs find it in ``.cache``. ``cosil report DIR`` reads a sweep directory.

The modules, in the order a sweep uses them: ``plan`` (the grid and its runs), ``manifest``
(``sweep.json``), ``scheduler`` (:func:`run_sweep`), ``engines`` (local processes or Ray
tasks), ``spawn`` (a job's pinned child process), ``worker`` (what that child runs),
``rundirs`` (what is read from run directories), ``summary`` (the table), ``lock``, ``jobs``.
"""

from cosil.sweep.engines import ENGINES
from cosil.sweep.plan import SweepRun, SweepSpec, parse_seeds, plan_runs
from cosil.sweep.scheduler import SweepResult, run_sweep
from cosil.sweep.summary import summary_rows

__all__ = [
    "ENGINES",
    "SweepResult",
    "SweepRun",
    "SweepSpec",
    "parse_seeds",
    "plan_runs",
    "run_sweep",
    "summary_rows",
]
