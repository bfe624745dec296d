"""Copy the small files of the study's finished runs into ``runs/`` beside this script.

    python docs/results/walker-cosil-coadapt/collect.py [STUDY_DIR]   # default ~/studies/walker
    python docs/results/walker-cosil-coadapt/collect.py ~/studies/walker-ablation-more ablation-more

Per completed run (its ``status`` file says ``completed``) of the study's ``main/``,
``ablation/`` and ``replay/`` folders: ``config.json``, ``meta.json``, ``metrics.csv``,
``designs.jsonl``, ``diagnostics.csv``, ``expert.json``, ``status`` and ``log.txt`` (no
buffers, checkpoints or policies), and each folder's ``sweep.json``, as the runs wrote them
(their paths are the study machine's). Links are skipped, never followed. Runs still going are
listed, not copied. A second argument copies the study's ``ablation/`` into ``runs/NAME``
instead (the ablation's seeds 3-5, a study of its own).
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
PARTS = ("main", "ablation", "replay")
HERE = Path(__file__).resolve().parent


def status(run: Path) -> str:
    path = run / "status"
    if path.is_symlink() or not path.is_file():
        return "unknown"
    return path.read_text().split("\n", 1)[0].strip()


def collect(study: Path, ablation_as: str = "ablation") -> None:
    for part in PARTS:
        if not (study / part).is_dir():
            continue
        into = ablation_as if part == "ablation" else part
        sweep = study / part / "sweep.json"  # the sweep's grid: the commands' settings
        if sweep.is_file() and not sweep.is_symlink():
            (HERE / "runs" / into).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(sweep, HERE / "runs" / into / "sweep.json")
        for run in sorted((study / part).glob("walker-*")):
            if run.is_symlink() or not run.is_dir():
                continue
            state = status(run)
            if state != "completed":
                print(f"{into}/{run.name}: {state}, not copied")
                continue
            out = HERE / "runs" / into / run.name
            out.mkdir(parents=True, exist_ok=True)
            for name in SMALL_FILES:
                src = run / name
                if src.is_file() and not src.is_symlink():
                    shutil.copyfile(src, out / name)
            print(f"{into}/{run.name}: copied")


if __name__ == "__main__":
    study = Path(sys.argv[1]) if len(sys.argv) > 1 else Path.home() / "studies" / "walker"
    collect(study, *sys.argv[2:3])
