"""Memory and time a report takes to read a long run's tables: a synthetic ``metrics.csv`` and
``diagnostics.csv`` of ``--rows`` episode rows, each read in a fresh process. Prints one JSON
object on its last line:

``{"rows": ..., "file_mb": ..., "metrics": {"rss_growth_mb": ..., "peak_alloc_mb": ...,
"s": ...}, "diagnostics": {...}}``

``rss_growth_mb`` is the reader's growth of the process's peak resident memory, ``peak_alloc_mb``
tracemalloc's peak (numpy reports its buffers to it) in a second read.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from cosil.runs.metrics import EPISODE_FIELDS

READ = """
import json, resource, sys, time, tracemalloc
from pathlib import Path
from cosil.analysis.runfiles import read_diagnostics, read_metrics
path, which = Path(sys.argv[1]), sys.argv[2]
read = read_metrics if which == "metrics" else (lambda p: read_diagnostics(p, []))
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
start = time.perf_counter()
read(path)
seconds = time.perf_counter() - start
growth = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base) / 1e3
tracemalloc.start()
read(path)
peak = tracemalloc.get_traced_memory()[1] / 1e6
print(json.dumps({"rss_growth_mb": round(growth, 1), "peak_alloc_mb": round(peak, 1),
                  "s": round(seconds, 2)}))
"""


def write_table(path: Path, rows: int) -> None:
    with open(path, "w") as f:
        f.write(",".join(EPISODE_FIELDS) + "\n")
        for i in range(rows):
            f.write(f"{i // 30},{i},{1234.5678901 + i},{-56.789 + i},1000,0,{i * 1.5}\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, default=400_000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "metrics.csv"
        write_table(path, args.rows)
        out: dict = {"rows": args.rows, "file_mb": round(path.stat().st_size / 1e6, 1)}
        for which in ("metrics", "diagnostics"):
            done = subprocess.run(
                [sys.executable, "-P", "-c", READ, str(path), which],
                capture_output=True, text=True, check=True,
            )  # fmt: skip
            out[which] = json.loads(done.stdout.strip().splitlines()[-1])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
