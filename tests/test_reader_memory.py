"""A long run's tables are read in memory proportional to the file, not to Python objects per
cell: a hostile folder's metrics.csv at the 1 GiB cap must not take many times that to report.

Peak allocations are measured with tracemalloc (numpy reports its buffers to it), so the bound
is about what the reader allocates, independent of the machine's speed or allocator."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np

from cosil.analysis.runfiles import read_diagnostics, read_metrics, whole_lines
from cosil.runs.files import read_text
from cosil.runs.metrics import EPISODE_FIELDS

ROWS = 20_000


def _table(path: Path) -> int:
    with open(path, "w") as f:
        f.write(",".join(EPISODE_FIELDS) + "\n")
        for i in range(ROWS):
            f.write(f"{i // 30},{i},{1234.5678901 + i},,1000,0,{i * 1.5}\n")
    return path.stat().st_size


def _peak(fn, *args) -> int:
    tracemalloc.start()
    try:
        fn(*args)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_metrics_are_read_in_a_few_times_the_file_size(tmp_path: Path) -> None:
    path = tmp_path / "metrics.csv"
    size = _table(path)
    cols = read_metrics(path)
    assert len(cols["episode"]) == ROWS and cols["env_return"][-1] == 1234.5678901 + ROWS - 1
    assert np.isnan(cols["il_return"]).all()
    # A list of float objects per column takes about 5x the file; a buffer of the 1 GiB cap per
    # read, hundreds of times more.
    assert _peak(read_metrics, path) < 4 * size


def test_diagnostics_are_read_without_a_dict_per_row(tmp_path: Path) -> None:
    path = tmp_path / "diagnostics.csv"
    size = _table(path)
    table = read_diagnostics(path, [])
    assert table is not None and len(table["episode"]) == ROWS
    assert _peak(read_diagnostics, path, []) < 8 * size  # a dict per row: over 20x


def test_a_small_file_is_read_without_a_buffer_of_the_cap(tmp_path: Path) -> None:
    path = tmp_path / "status"
    path.write_text("running\n")
    assert _peak(read_text, path, 1 << 30) < 1 << 20


def test_whole_lines_leaves_out_a_torn_last_line(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    path.write_text("a,b\n1,2\n\n3,")
    assert list(whole_lines(path)) == ["a,b", "1,2", ""]
