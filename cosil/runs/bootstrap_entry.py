"""What a run copies from the shared bootstrap entry (``<cache>/bootstrap/<key>/``) when it
adopts it, checked before it does: the rows its final checkpoint counts in ``metrics.csv``,
``diagnostics.csv`` and ``designs.jsonl``, each design's policy, and the buffer chunks. An entry
that fails is set aside and rebuilt by the caller (:func:`cosil.runs.lifecycle.
prepare_bootstrap`), never handed to a run: a NaN score or a torn table would otherwise become
the adopting run's own, and surface later as a refusal naming that run's files."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosil.coadapt.diagnostics import DIAGNOSTIC_FIELDS
from cosil.runs.checkpoint import CheckpointError, verify
from cosil.runs.files import TABLE_LIMIT, UnreadableFile, loads_json, read_text
from cosil.runs.metrics import EPISODE_FIELDS

__all__ = ["BadEntry", "check_adoptable"]

#: The fields of a design record that its checkpoint holds too.
_CHECKED = ("design_id", "design", "score", "episodes")


class BadEntry(ValueError):
    """A file of the bootstrap entry is not what its final checkpoint counts."""


def check_adoptable(path: Path, meta: dict[str, Any], designs: Sequence[dict[str, Any]]) -> None:
    """Raise :class:`BadEntry` (naming the file) unless every file a run adopting the entry at
    ``path`` copies is whole and agrees with its final checkpoint: ``meta`` is that checkpoint's
    record (rows counted, the P manifest), ``designs`` its state's design records, both
    verified by their digests."""
    returns = [r for d in designs for r in d.get("env_returns", [])]
    rows = meta["metrics_rows"]
    counted = returns if len(returns) == rows else None
    _check_table(path / "metrics.csv", EPISODE_FIELDS, rows, exact=True, returns=counted)
    rows = meta.get("diagnostics_rows", 0)
    if rows or (path / "diagnostics.csv").exists():  # an older run's may lack new columns
        _check_table(path / "diagnostics.csv", DIAGNOSTIC_FIELDS, rows, exact=False)
    _check_designs(path / "designs.jsonl", meta["design_rows"], designs)
    for record in designs[: meta["design_rows"]]:
        _check_policy(path / "policies" / f"design-{record['design_id']:04d}.cosil")
    for policy in (path / "policies").glob("design-*.cosil"):
        _plain(policy)  # copied too: a link among them would be followed
    for chunk in meta["p_manifest"]["chunks"]:
        _plain(path / "buffers" / "P" / chunk["file"])


def _text(path: Path) -> str:
    try:
        return read_text(path, TABLE_LIMIT)
    except FileNotFoundError:
        raise BadEntry(f"{path} is missing") from None
    except UnreadableFile as exc:
        raise BadEntry(str(exc)) from None


def _check_table(
    path: Path,
    fields: Sequence[str],
    rows: int,
    *,
    exact: bool,
    returns: Sequence[float] | None = None,
) -> None:
    """The header (``fields``, or some of them unless ``exact``) and the first ``rows`` rows:
    every cell a finite number or empty, episodes counting up from 0, and the episode returns
    those of the checkpoint (``returns``, where given)."""
    lines = _text(path).splitlines()
    header = lines[0].split(",") if lines else []
    if not header or (header != list(fields) if exact else not set(header) <= set(fields)):
        raise BadEntry(f"{path} does not start with the header cosil writes ({','.join(fields)})")
    if len(lines) - 1 < rows:
        raise BadEntry(f"{path} holds {len(lines) - 1} rows; its checkpoint counts {rows}")
    episode = header.index("episode") if "episode" in header else None
    for i, cells in enumerate(csv.reader(lines[1 : rows + 1])):
        ok = len(cells) == len(header) and all(map(_number_or_empty, cells))
        if ok and episode is not None:
            ok = float(cells[episode]) == i
        if ok and returns is not None:
            ok = float(cells[header.index("env_return")]) == returns[i]
        if not ok:
            shown = ",".join(cells)[:80]
            raise BadEntry(f"{path} line {i + 2} is not the row its checkpoint counts ({shown!r})")


def _number_or_empty(cell: str) -> bool:
    try:
        return cell == "" or math.isfinite(float(cell))
    except ValueError:
        return False


def _check_designs(path: Path, rows: int, designs: Sequence[dict[str, Any]]) -> None:
    """The first ``rows`` design records, each the checkpoint's (``designs``)."""
    lines = _text(path).splitlines()
    if len(lines) < rows or len(designs) < rows:
        raise BadEntry(f"{path} holds {len(lines)} records; its checkpoint counts {rows}")
    for n, (line, want) in enumerate(zip(lines[:rows], designs, strict=False), 1):
        try:
            record = loads_json(line, f"{path} line {n}")
        except UnreadableFile as exc:
            raise BadEntry(str(exc)) from None
        same = isinstance(record, dict) and all(
            k in record and record[k] == _listed(want.get(k)) for k in _CHECKED
        )
        if not same:
            raise BadEntry(f"{path} line {n} is not the design record its checkpoint holds")


def _listed(value: Any) -> Any:
    """A checkpoint's value as JSON gives it back (an array as a list)."""
    return np.asarray(value).tolist() if isinstance(value, np.ndarray | np.generic) else value


def _check_policy(path: Path) -> None:
    _plain(path)
    try:
        verify(path)
    except FileNotFoundError:
        raise BadEntry(f"{path} is missing (the policy of a bootstrap design)") from None
    except (CheckpointError, OSError) as exc:
        raise BadEntry(str(exc)) from None


def _plain(path: Path) -> None:
    """A plain file: an adopting run copies it, and a link could point anywhere."""
    if path.is_symlink():
        what = "a symbolic link"
    elif not path.exists():
        what = "missing"
    elif not path.is_file():
        what = "not a regular file"
    else:
        return
    raise BadEntry(f"{path} is {what}; an adopting run copies it")
