"""Designs to replay: the designs another run trained after its bootstrap, read from its
``designs.jsonl``, so that a second method can learn on exactly those designs (the controlled
protocol of ``cosil train --design-sequence FILE``: learning compared design by design).

The file is data: each line is parsed as JSON and only its ``phase`` and ``design`` are read.
"""

from __future__ import annotations

import errno
import json
import math
import os
from pathlib import Path

from cosil.runs.atomic import describe_os_error
from cosil.runs.files import TABLE_LIMIT, UnreadableFile, read_bytes


def read_design_sequence(path: str | os.PathLike[str]) -> tuple[tuple[float, ...], ...]:
    """The ``design`` of every record of ``path`` (a designs.jsonl) whose phase is not
    ``bootstrap``, in file order; raises ``ValueError`` naming the file and line of anything
    that is not such a record (a torn last line included), and for a file with none."""
    path = Path(path)
    try:
        data = read_bytes(path, TABLE_LIMIT)
    except OSError as exc:  # absent, unreadable ...
        cause = "no such file" if exc.errno == errno.ENOENT else describe_os_error(exc)
        raise ValueError(f"--design-sequence {path}: {cause}") from None
    except UnreadableFile as exc:  # a link, a FIFO, too large ...
        raise ValueError(f"--design-sequence: {exc}") from None
    designs = []
    for number, line in enumerate(data.decode("utf-8", "replace").split("\n"), start=1):
        if line.strip():
            design = _design_of(line, f"--design-sequence {path}, line {number}")
            if design is not None:
                designs.append(design)
    if not designs:
        raise ValueError(f"--design-sequence {path}: no design after the bootstrap in it")
    return tuple(designs)


def _design_of(line: str, where: str) -> tuple[float, ...] | None:
    """The record's design, None for a bootstrap design."""
    try:
        record = json.loads(line)
    except (ValueError, RecursionError) as exc:
        raise ValueError(f"{where}: not a JSON record ({type(exc).__name__})") from None
    if not isinstance(record, dict) or not isinstance(record.get("design"), list):
        raise ValueError(f"{where}: a design record needs a 'design' list")
    if record.get("phase") == "bootstrap":
        return None
    values = record["design"]
    try:
        design = tuple(float(v) for v in values if not isinstance(v, bool | str))
    except (TypeError, OverflowError):
        design = ()
    if not design or len(design) != len(values) or not all(map(math.isfinite, design)):
        raise ValueError(f"{where}: 'design' must be finite numbers, got {str(values):.200}")
    return design
