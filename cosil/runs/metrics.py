"""Append-only run tables (metrics.csv, designs.jsonl) and a fault-tolerant TensorBoard writer.

Durability: every row is flushed and fsynced as it is appended. An episode takes seconds to
minutes and an fsync about a millisecond, so the cost is negligible, and it guarantees that
every row a checkpoint counts is on disk before that checkpoint is written (the checkpoint
stores ``n_rows`` and resume calls ``truncate_to(n_rows)`` to drop rows written after it).

A line torn by a crash mid-write (no trailing newline) is dropped with a warning when the file
is reopened, so the tables always hold whole rows.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosil.runs.atomic import RunDirError, describe_os_error, open_nofollow
from cosil.runs.files import TABLE_LIMIT

__all__ = ["EPISODE_FIELDS", "DesignLog", "EpisodeLog", "TBWriter"]

EPISODE_FIELDS = (
    "design_id",
    "episode",
    "env_return",
    "il_return",
    "episode_length",
    "unstable",
    "wall_time",
)


class _LineLog:
    """A file of newline-terminated records after ``len(header)`` header lines."""

    def __init__(self, path: str | os.PathLike[str], header: Sequence[str], durable: bool) -> None:
        self.path = Path(path)
        self.durable = durable
        self._header = [h.rstrip("\n") + "\n" for h in header]
        fd = open_nofollow(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT)
        if (size := os.fstat(fd).st_size) > TABLE_LIMIT:  # read whole below: bound it first
            os.close(fd)
            raise RunDirError(
                f"{self.path} holds {size} bytes, more than the {TABLE_LIMIT} a run's table "
                "may; it is not the file the run wrote: restore it from a copy of the run",
                self.path,
            )
        self._f = os.fdopen(fd, "ab+")  # kept open for the run; see close()
        data = self._read_all()
        if data and not data.endswith(b"\n"):
            keep = data.rfind(b"\n") + 1
            warnings.warn(
                f"{self.path}: dropping a torn last line ({len(data) - keep} bytes) "
                "left by an interrupted write",
                RuntimeWarning,
                stacklevel=3,
            )
            self._truncate_bytes(keep)
            data = data[:keep]
        lines = self._decode(data).splitlines(keepends=True)
        if not lines and self._header:
            self._write("".join(self._header))
            lines = list(self._header)
        elif lines[: len(self._header)] != self._header:
            raise RunDirError(
                f"{self.path} does not start with the expected header "
                f"{self._header!r}; it was written by something else",
                self.path,
            )
        self._n_rows = len(lines) - len(self._header)

    @property
    def n_rows(self) -> int:
        """Records in the file (header excluded)."""
        return self._n_rows

    def _sync(self) -> None:
        self._f.flush()
        if self.durable:
            os.fsync(self._f.fileno())

    def _truncate_bytes(self, size: int) -> None:
        self._f.truncate(size)
        self._f.seek(0, os.SEEK_END)
        self._sync()

    def _write(self, text: str) -> None:
        before = os.fstat(self._f.fileno()).st_size  # rows are flushed, so this is exact
        try:
            self._f.write(text.encode("utf-8"))
            self._sync()
        except OSError as exc:
            # Leave whole rows only: undo the partial write if the disk lets us.
            with contextlib.suppress(OSError):
                self._f.truncate(before)
            raise RunDirError(
                f"cannot append to {self.path}: {describe_os_error(exc)}", self.path, exc.errno
            ) from exc

    def _append_line(self, line: str) -> None:
        self._write(line)
        self._n_rows += 1

    def truncate_to(self, n_rows: int) -> None:
        """Keep the header and the first ``n_rows`` records (resume from a checkpoint)."""
        if not isinstance(n_rows, int) or not 0 <= n_rows <= self._n_rows:
            raise ValueError(
                f"n_rows = {n_rows!r}; allowed: 0..{self._n_rows} (records in {self.path.name})"
            )
        data = self._read_all()
        pos = 0
        for _ in range(len(self._header) + n_rows):
            pos = data.index(b"\n", pos) + 1
        try:
            self._truncate_bytes(pos)
        except OSError as exc:
            raise RunDirError(
                f"cannot truncate {self.path}: {describe_os_error(exc)}", self.path, exc.errno
            ) from exc
        self._n_rows = n_rows

    def _read_all(self) -> bytes:
        """The file's bytes, read through the open descriptor (never re-opened by name)."""
        self._f.flush()
        return os.pread(self._f.fileno(), os.fstat(self._f.fileno()).st_size, 0)

    def _decode(self, data: bytes) -> str:
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise RunDirError(
                f"{self.path} is not UTF-8 text (byte {exc.start}); the file was damaged: "
                "restore it from a copy of the run",
                self.path,
            ) from None

    def _lines(self) -> list[str]:
        return self._decode(self._read_all()).splitlines()[len(self._header) :]

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> _LineLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return repr(v)  # shortest string that reads back to the same float
    return str(v)


class EpisodeLog(_LineLog):
    """metrics.csv: one row per episode with ``fields`` (default ``EPISODE_FIELDS``).

    ``wall_time`` defaults to the current Unix time; ``il_return`` may be None (no IL reward);
    booleans are written as 1/0.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        fields: Sequence[str] = EPISODE_FIELDS,
        *,
        durable: bool = True,
    ) -> None:
        self.fields = tuple(fields)
        super().__init__(path, [",".join(self.fields)], durable)

    def append(self, row: Mapping[str, Any] | None = None, **values: Any) -> None:
        """Append one episode; every field must be given (``wall_time`` has a default)."""
        values = {**(row or {}), **values}
        if "wall_time" in self.fields:
            values.setdefault("wall_time", time.time())
        missing = [f for f in self.fields if f not in values]
        extra = [k for k in values if k not in self.fields]
        if missing or extra:
            raise ValueError(
                f"episode row: missing fields {missing}, unknown fields {extra}; "
                f"allowed: {list(self.fields)}"
            )
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow([_cell(values[f]) for f in self.fields])
        self._append_line(buf.getvalue())

    def check_rows(self, n_rows: int) -> None:
        """Refuse (``RunDirError`` naming the file and line) if one of the first ``n_rows``
        records is not a row this log wrote: every field, each a number or empty, and the
        ``episode`` column counting up from the first row's."""
        episode = self.fields.index("episode") if "episode" in self.fields else None
        first = None
        for i, cells in enumerate(csv.reader(self._lines()[:n_rows])):
            ok = len(cells) == len(self.fields) and all(map(_number_or_empty, cells))
            if ok and episode is not None:
                first = int(float(cells[episode])) if first is None else first
                ok = float(cells[episode]) == first + i
            if not ok:
                raise RunDirError(
                    f"{self.path} line {len(self._header) + i + 1} is not an episode row "
                    f"({','.join(cells)[:80]!r}); the file was edited or damaged: restore it, or "
                    "start the run over with --restart",
                    self.path,
                )

    def rows(self) -> list[dict[str, str]]:
        """All rows as dicts of strings (as csv.DictReader gives them)."""
        return list(csv.DictReader(self._lines(), fieldnames=list(self.fields)))


def _number_or_empty(cell: str) -> bool:
    """A finite number or empty: no episode cosil writes has a NaN or infinite value."""
    try:
        return cell == "" or math.isfinite(float(cell))
    except ValueError:
        return False


def _json_default(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"{type(v).__qualname__} is not JSON-serialisable")


class DesignLog(_LineLog):
    """designs.jsonl: one JSON object per evaluated design."""

    def __init__(self, path: str | os.PathLike[str], *, durable: bool = True) -> None:
        super().__init__(path, [], durable)

    def append(
        self,
        design_id: int,
        design: Sequence[float] | np.ndarray,
        score: float | None,
        episodes: int,
        optimiser: Mapping[str, Any] | None = None,
        **extra: Any,
    ) -> None:
        """Append a design record; ``optimiser`` is the design optimiser's result dict."""
        if score is not None and not math.isfinite(float(score)):
            raise ValueError(f"score = {score!r}; allowed: a finite number or None")
        record = {
            "design_id": design_id,
            "design": np.asarray(design, float).tolist(),
            "score": score,
            "episodes": episodes,
            "optimiser": optimiser,
            **extra,
        }
        try:
            line = json.dumps(record, default=_json_default, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"design record {design_id} is not JSON-serialisable: {exc}") from exc
        self._append_line(line + "\n")

    def records(self) -> list[dict[str, Any]]:
        return [json.loads(line) for line in self._lines()]


class TBWriter:
    """TensorBoard scalars under ``log_dir`` that never stop the run.

    If tensorboardX is missing or a write fails, it warns once and becomes a no-op. On resume
    pass ``purge_step`` (the checkpoint's step) so TensorBoard hides events logged after it.
    """

    def __init__(
        self,
        log_dir: str | os.PathLike[str],
        *,
        purge_step: int | None = None,
        flush_secs: int = 30,
        enabled: bool = True,
    ) -> None:
        self.log_dir = Path(log_dir)
        self._writer: Any = None
        self._warned = False
        if not enabled:
            return
        try:
            from tensorboardX import SummaryWriter

            self._writer = SummaryWriter(
                str(self.log_dir), purge_step=purge_step, flush_secs=flush_secs
            )
        except Exception as exc:  # noqa: BLE001 - any failure only disables live curves
            self._fail(exc)

    @property
    def enabled(self) -> bool:
        return self._writer is not None

    def _fail(self, exc: BaseException) -> None:
        self._writer = None
        if not self._warned:
            self._warned = True
            warnings.warn(
                f"TensorBoard logging disabled ({type(exc).__name__}: {exc}); the run "
                "continues and metrics.csv is unaffected",
                RuntimeWarning,
                stacklevel=3,
            )

    def scalar(self, tag: str, value: float, step: int) -> None:
        if self._writer is not None:
            try:
                self._writer.add_scalar(tag, float(value), int(step))
            except Exception as exc:  # noqa: BLE001
                self._fail(exc)

    def scalars(self, values: Mapping[str, float], step: int) -> None:
        for tag, v in values.items():
            if v is not None:
                self.scalar(tag, v, step)

    def flush(self) -> None:
        if self._writer is not None:
            try:
                self._writer.flush()
            except Exception as exc:  # noqa: BLE001
                self._fail(exc)

    def close(self) -> None:
        if self._writer is not None:
            try:
                self._writer.close()
            except Exception as exc:  # noqa: BLE001
                self._fail(exc)
            self._writer = None

    def abandon(self) -> None:
        """Drop the writer without waiting for its thread, after an abort: a KeyboardInterrupt
        raised inside tensorboardX's queue can leave that thread waiting forever, and
        ``close`` joins it. Events not yet flushed are lost; a resume hides those logged after
        its checkpoint anyway (``purge_step``)."""
        self._writer = None

    def __enter__(self) -> TBWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
