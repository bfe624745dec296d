"""Copy the small files of the study's finished runs into ``runs/`` beside this script.

    python docs/results/walker-design-search/collect.py [STUDY_DIR]
    # default ~/studies/walker-design-search

Per completed run (its ``status`` file says ``completed``) of the study's four variants
(``coadapt/``, ``random/``, ``cosil/``, ``cosil-qrl/``, one sweep folder ``seedS`` per seed):
``config.json``, ``meta.json``, ``metrics.csv``, ``designs.jsonl``, ``diagnostics.csv``,
``expert.json``, ``status`` and ``log.txt`` (no buffers, checkpoints or policies) into
``runs/VARIANT/RUN``, and the ``sweep.json`` of each sweep with a completed run as
``runs/VARIANT/sweep-seedS.json``, as the runs wrote them (their paths are the study machine's).
Links are skipped, never followed. Runs still going are listed, not copied.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

SMALL_FILES = (
    "config.json",
    "meta.json",
    "metrics.csv",
    "designs.jsonl",
    "diagnostics.csv",
    "expert.json",
    "status",
    "log.txt",
)
#: The four variants, and the reward-scale screen (``~/studies/walker-reward-scale``:
#: ``collect.py ~/studies/walker-reward-scale``).
VARIANTS = ("coadapt", "random", "cosil", "cosil-qrl", "coadapt-authors")
HERE = Path(__file__).resolve().parent


def status(run: Path) -> str:
    path = run / "status"
    if path.is_symlink() or not path.is_file():
        return "unknown"
    return path.read_text().split("\n", 1)[0].strip()


def collect(study: Path) -> None:
    for variant in VARIANTS:
        for folder in sorted((study / variant).glob("seed*")):
            if not folder.is_symlink() and folder.is_dir():
                collect_sweep(folder, variant)


def collect_sweep(folder: Path, variant: str) -> None:
    copied = 0
    for run in sorted(folder.glob("walker-*")):
        if run.is_symlink() or not run.is_dir():
            continue
        state = status(run)
        if state != "completed":
            print(f"{variant}/{run.name}: {state}, not copied")
            continue
        out = HERE / "runs" / variant / run.name
        out.mkdir(parents=True, exist_ok=True)
        for name in SMALL_FILES:
            src = run / name
            if src.is_file() and not src.is_symlink():
                shutil.copyfile(src, out / name)
        copied += 1
        print(f"{variant}/{run.name}: copied")
    sweep = folder / "sweep.json"  # the sweep's grid: the commands' settings
    if copied and sweep.is_file() and not sweep.is_symlink():
        shutil.copyfile(sweep, HERE / "runs" / variant / f"sweep-{folder.name}.json")


if __name__ == "__main__":
    default = Path.home() / "studies" / "walker-design-search"
    collect(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
