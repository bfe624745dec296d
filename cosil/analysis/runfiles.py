"""Reading a run directory's tables and optional files (diagnostics.csv, expert.json).

Both are newer than the report: an absent file means the run has none (``None``), and any
column or key the report does not know is kept as it is. ``diagnostics.csv`` holds one row per
episode (``design_id``, ``episode``, then the learner's diagnostics, see
:data:`DIAGNOSTIC_COLUMNS`); an empty cell is "not available" and reads as NaN, and so does a
cell that is not a number (diagnostics must never stop a report; such cells are counted in a
note). A torn last line of a live run is left out, as for ``metrics.csv``.

Also the run's tables, each row checked for what the report must be able to compute with:
``metrics.csv`` (:func:`read_metrics`), ``designs.jsonl`` (:func:`read_design_lines`,
:func:`check_design_record`), and the config's ``score_top_fraction`` (:func:`top_fraction`).
"""

from __future__ import annotations

import csv
import functools
import math
import os
from array import array
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cosil.coadapt.diagnostics import DIAGNOSTIC_FIELDS
from cosil.runs.files import TABLE_LIMIT, UnreadableFile, loads_json, read_json, read_text
from cosil.runs.metrics import EPISODE_FIELDS

__all__ = [
    "DIAGNOSTIC_COLUMNS",
    "check_design_record",
    "expert_summary",
    "read_diagnostics",
    "read_design_lines",
    "read_expert",
    "read_metrics",
    "top_fraction",
    "whole_lines",
]

#: The columns the training loop writes (any may be missing in older runs).
DIAGNOSTIC_COLUMNS = DIAGNOSTIC_FIELDS


def whole_lines(path: Path) -> Iterator[str]:
    """The file's complete lines, one at a time (a long run's table is never held as a list of
    lines): a last line without newline is being written (the run is live) or was torn by a
    crash, and is left out. The file is read whole first, so a FIFO or device is an error (never
    a hang) before the first line."""
    text = read_text(path, TABLE_LIMIT)

    def lines() -> Iterator[str]:
        start = 0
        while (end := text.find("\n", start)) != -1:
            yield text[start:end]
            start = end + 1

    return lines()


def read_diagnostics(path: Path, notes: list[str]) -> dict[str, NDArray[np.float64]] | None:
    """``diagnostics.csv``'s columns as float arrays (NaN = not available), rows sorted by
    episode, or ``None`` when the file is absent or has no header; ``notes`` gets what was off."""
    if not os.path.lexists(path):
        return None
    try:
        reader = csv.reader(whole_lines(path))
        # A repeated name keeps its last column, as csv.DictReader does.
        where = {f: i for i, f in enumerate(next(reader, [])) if f}
        columns = {f: array("d") for f in where}
        bad = dict.fromkeys(where, 0)
        for cells in reader:
            if cells:  # csv.DictReader skips blank lines
                for f, i in where.items():
                    columns[f].append(_cell(cells[i] if i < len(cells) else None, bad, f))
    except (OSError, UnreadableFile, csv.Error) as exc:
        notes.append(f"diagnostics.csv unreadable ({exc}); left out")
        return None
    if not where:
        return None
    table: dict[str, NDArray[np.float64]] = {}
    for f, column in columns.items():
        if bad[f] and f not in DIAGNOSTIC_COLUMNS:
            continue  # a newer column that is not numeric: nothing the report can draw
        if bad[f]:
            notes.append(f"diagnostics.csv: {f}: {bad[f]} cells not numbers (read as missing)")
        table[f] = np.array(column, dtype=np.float64)
    if "episode" in table:
        order = np.argsort(table["episode"], kind="stable")
        table = {f: v[order] for f, v in table.items()}
    return table


def _cell(value: str | None, bad: dict[str, int], field: str) -> float:
    if value is None or value.strip() == "":
        return math.nan
    try:
        return float(value)
    except ValueError:
        bad[field] += 1
        return math.nan


def read_expert(path: Path, notes: list[str]) -> dict[str, Any] | None:
    """``expert.json`` (``design``, ``training_returns``, ``demo_returns``), or ``None``."""
    if not os.path.lexists(path):
        return None
    try:
        value = read_json(path)
    except (OSError, UnreadableFile) as exc:
        notes.append(f"expert.json unreadable ({exc}); left out")
        return None
    if not isinstance(value, dict):
        notes.append(f"expert.json holds a {type(value).__name__}; left out")
        return None
    return value


def _numbers(value: Any) -> list[float]:
    if not isinstance(value, list):
        return []
    numbers = [v for v in value if isinstance(v, int | float) and not isinstance(v, bool)]
    return [float(v) for v in numbers if abs(v) < 1e300]  # a huge int overflows a float


def expert_summary(expert: dict[str, Any] | None) -> dict[str, float | None]:
    """The expert's mean demonstration return and last training return (``None`` if unknown)."""
    demos = _numbers((expert or {}).get("demo_returns"))
    training = _numbers((expert or {}).get("training_returns"))
    return {
        "expert_demo_return_mean": float(np.mean(demos)) if demos else None,
        "expert_last_training_return": training[-1] if training else None,
    }


def check_design_record(record: Any, path: Path, n: int) -> None:
    """A design record is an object with an integer ``design_id`` and a list of numbers."""
    if not isinstance(record, dict):
        raise ValueError(f"{path} line {n}: a {type(record).__name__}; allowed: a JSON object")
    did, design = record.get("design_id"), record.get("design")
    if not isinstance(did, int) or isinstance(did, bool) or did < 0:
        raise ValueError(f"{path} line {n}: design_id = {did!r}; allowed: an integer >= 0")
    if not isinstance(design, list) or not design or not all(map(_finite, design)):
        shown = str(design)[:80]
        raise ValueError(f"{path} line {n}: design = {shown}; allowed: a list of finite numbers")
    score, episodes = record.get("score"), record.get("episodes")
    if score is not None and not _finite(score):
        raise ValueError(
            f"{path} line {n}: score = {score!r:.80}; allowed: a finite number or null"
        )
    if episodes is not None and (not _int(episodes) or episodes < 0):
        raise ValueError(
            f"{path} line {n}: episodes = {episodes!r:.80}; allowed: an integer >= 0 or null"
        )


def _int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _finite(x: Any) -> bool:
    """A JSON number a float holds (a 400-digit integer is none)."""
    return (_int(x) and abs(x) < 1e300) or (isinstance(x, float) and math.isfinite(x))


def top_fraction(config: dict[str, Any], path: Path) -> float:
    top = config.get("score_top_fraction", 0.2)
    if not _finite(top) or not 0 < top <= 1:
        raise ValueError(
            f"{path}: score_top_fraction = {str(top)[:80]}; allowed: a number in (0, 1]"
        )
    return float(top)


_NEEDED = EPISODE_FIELDS  #: the columns metrics.csv must have


def read_metrics(path: Path) -> dict[str, NDArray]:
    """``metrics.csv``'s columns as arrays (none if it is missing); a row that is not an
    episode row is a ``ValueError`` naming its line."""
    columns = {k: array("d") for k in _NEEDED}  # 8 bytes a value, not a float object
    if os.path.lexists(path):
        reader = csv.reader(whole_lines(path))
        header = next(reader, [])
        missing = [k for k in _NEEDED if k not in header]
        if missing:
            raise ValueError(f"{path}: header lacks {missing}; expected {list(_NEEDED)}")
        where = [header.index(k) for k in _NEEDED]
        for cells in reader:
            row = _metrics_row(cells, len(header), where, f"{path} line {reader.line_num}")
            for column, v in zip(columns.values(), row, strict=True):
                column.append(v)

    def num(k: str, dtype: Any) -> NDArray:
        return np.frombuffer(columns[k], dtype=np.float64).astype(dtype)

    return {
        "design_id": num("design_id", np.int64),
        "episode": num("episode", np.int64),
        "env_return": num("env_return", np.float64),
        "il_return": num("il_return", np.float64),
        "episode_length": num("episode_length", np.int64),
        "unstable": num("unstable", np.float64) > 0,
        "wall_time": num("wall_time", np.float64),
    }


def _metrics_row(cells: list[str], width: int, where: list[int], line: str) -> list[float]:
    """One episode row's values (``il_return`` may be empty: NaN), or a ``ValueError`` naming
    the line: a short row, a non-number, a NaN or infinite value (no run writes one)."""
    if len(cells) != width:
        raise ValueError(f"{line} has {len(cells)} cells; expected {width} (the header's)")
    values = []
    for k, i in zip(_NEEDED, where, strict=True):
        cell = cells[i].strip()
        try:
            value = math.nan if cell == "" and k == "il_return" else float(cell)
        except ValueError:
            value = None
        if value is None or (k != "il_return" and not math.isfinite(value)):
            raise ValueError(f"{line}: {k} = {cell[:40]!r}; allowed: a finite number")
        values.append(value)
    return values


def read_design_lines(path: Path, robot: str) -> list[dict[str, Any]]:
    """The records of ``designs.jsonl`` (none if it is missing), in file order, each design of
    ``robot``'s width (one of another width would break every plot of its task)."""
    if not os.path.lexists(path):
        return []
    width = _design_width(robot)
    records = []
    for n, line in enumerate(whole_lines(path), 1):
        if line.strip():
            record = loads_json(line, f"{path} line {n}")
            check_design_record(record, path, n)
            if width is not None and len(record["design"]) != width:
                raise ValueError(
                    f"{path} line {n}: design has {len(record['design'])} values; allowed: "
                    f"{width} ({robot}'s design parameters)"
                )
            width = len(record["design"]) if width is None else width
            records.append(record)
    return records


@functools.lru_cache(maxsize=32)
def _design_width(robot: str) -> int | None:
    """How many design parameters ``robot`` has; None if it cannot be made here (a robot of a
    module not imported: then the run's first record sets the width)."""
    try:
        import cosil.envs

        env = cosil.envs.make(robot).unwrapped
        try:
            return int(env.design_space.shape[0])
        finally:
            env.close()
    except Exception:  # noqa: BLE001 - an unknown robot is reported elsewhere, by name
        return None
