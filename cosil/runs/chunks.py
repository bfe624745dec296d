"""Append-only chunked storage for a growing buffer (the all-designs buffer P).

Rewriting P whole at every checkpoint would make each checkpoint cost O(run length). Instead
each ``sync`` writes only the rows added since the last one as a new chunk file
(``<dir>/chunk-<index>.cosil``, the checkpoint container format, so each chunk carries its own
SHA-256). The checkpoint stores only ``store.manifest()``: a small JSON-able dict listing the
chunk files it relies on, their row counts and digests::

    {"format": 1, "n_rows": 1000, "columns": {"obs": ["<f4", [23]], ...},
     "chunks": [{"file": "chunk-000000.cosil", "rows": 1000, "sha256": "..."}]}

A chunk written after the last checkpoint (crash before the checkpoint landed) is not in that
checkpoint's manifest, so a store reopened from it never reads it, and the next append
atomically overwrites it. Loading checks every chunk against the digest in the manifest.

Typical use::

    store = ChunkedArrayStore(run.buffers_dir / "P")          # new run
    ckpt["P"] = store.sync(P.arrays, P.total_added)            # at each checkpoint
    ...
    store = ChunkedArrayStore(run.buffers_dir / "P", manifest=ckpt["P"])   # resume
    store.load(out=P.arrays)                                    # refill the buffer
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cosil.runs.atomic import ensure_dir
from cosil.runs.checkpoint import CheckpointError, load_tree, save_tree, verify
from cosil.runs.files import HeldDir

__all__ = ["ChunkedArrayStore"]

_FORMAT = 1


class ChunkedArrayStore:
    """Rows of named columns, stored as immutable chunk files; see the module docstring."""

    def __init__(
        self,
        directory: str | os.PathLike[str],
        manifest: Mapping[str, Any] | None = None,
        *,
        prefix: str = "chunk",
        create: bool = True,
    ) -> None:
        self.directory = Path(directory)
        if create:  # a writer's; a reader (``create=False``) leaves a missing folder missing
            ensure_dir(self.directory.parent)
        self.held = HeldDir(self.directory, create=create)  # written through its descriptor
        self.prefix = prefix
        self._chunks: list[dict[str, Any]] = []
        self._columns: dict[str, tuple[np.dtype, tuple[int, ...]]] | None = None
        self._n_rows = 0
        if manifest is not None:
            self._restore(manifest)

    # -- state -----------------------------------------------------------------------------
    def _restore(self, manifest: Mapping[str, Any]) -> None:
        if manifest.get("format") != _FORMAT:
            raise ValueError(f"manifest['format'] = {manifest.get('format')!r}; allowed: {_FORMAT}")
        chunks = [dict(c) for c in manifest["chunks"]]
        names = re.compile(rf"^{re.escape(self.prefix)}-\d{{6}}\.cosil$")
        for c in chunks:  # a manifest names files in this directory only
            if not isinstance(c.get("file"), str) or not names.match(c["file"]):
                raise ValueError(f"manifest chunk file {c.get('file')!r} is not a chunk name")
        n = int(manifest["n_rows"])
        if sum(int(c["rows"]) for c in chunks) != n:
            raise ValueError(f"manifest['n_rows'] = {n} does not match its chunks' row total")
        cols = manifest.get("columns")
        self._columns = (
            None if cols is None else {k: (np.dtype(d), tuple(s)) for k, (d, s) in cols.items()}
        )
        self._chunks, self._n_rows = chunks, n

    @property
    def n_rows(self) -> int:
        """Rows stored (and referenced by ``manifest()``)."""
        return self._n_rows

    def manifest(self) -> dict[str, Any]:
        """JSON-able description of the stored rows; put this in the checkpoint."""
        cols = (
            None
            if self._columns is None
            else {k: [d.str, list(s)] for k, (d, s) in self._columns.items()}
        )
        return {
            "format": _FORMAT,
            "n_rows": self._n_rows,
            "columns": cols,
            "chunks": [dict(c) for c in self._chunks],
        }

    # -- writing ---------------------------------------------------------------------------
    def _check(self, arrays: Mapping[str, np.ndarray]) -> int:
        if not arrays:
            raise ValueError("arrays is empty; allowed: a dict of column name -> array")
        rows = {k: np.shape(v)[0] if np.ndim(v) else None for k, v in arrays.items()}
        if None in rows.values() or len(set(rows.values())) != 1:
            raise ValueError(f"arrays must all have the same number of rows; got {rows}")
        if self._columns is None:
            self._columns = {}
            for k, v in arrays.items():
                v = np.asarray(v)
                if v.dtype.hasobject:
                    raise ValueError(f"arrays[{k!r}] has dtype object; allowed: numeric dtypes")
                self._columns[k] = (v.dtype, v.shape[1:])
        else:
            if set(arrays) != set(self._columns):
                raise ValueError(
                    f"arrays columns {sorted(arrays)} differ from the store's "
                    f"{sorted(self._columns)}"
                )
            for k, (dtype, tail) in self._columns.items():
                v = arrays[k]
                if np.asarray(v).dtype != dtype or np.shape(v)[1:] != tail:
                    raise ValueError(
                        f"arrays[{k!r}] has dtype {np.asarray(v).dtype} and row "
                        f"shape {np.shape(v)[1:]}; the store holds {dtype} {tail}"
                    )
        return next(iter(rows.values()))

    def append(self, arrays: Mapping[str, np.ndarray]) -> dict[str, Any]:
        """Store ``arrays`` (equal row counts) as one new chunk; returns the new manifest.

        Zero rows write nothing. The chunk is durable before the in-memory manifest changes,
        so a failed write (``RunDirError``) leaves the store as it was.
        """
        rows = self._check(arrays)
        if rows == 0:
            return self.manifest()
        assert self._columns is not None
        index = len(self._chunks)
        name = f"{self.prefix}-{index:06d}.cosil"
        tree = {k: np.asarray(arrays[k]) for k in self._columns}
        digest = save_tree(
            self.directory / name,
            tree,
            meta={"chunk": index, "first_row": self._n_rows, "rows": rows},
            dir_fd=self.held.check(),
        )
        self._chunks.append({"file": name, "rows": rows, "sha256": digest})
        self._n_rows += rows
        return self.manifest()

    def sync(self, buffer_arrays: Mapping[str, np.ndarray], n_rows: int) -> dict[str, Any]:
        """Store rows ``[self.n_rows, n_rows)`` of a buffer; returns the manifest.

        ``n_rows`` counts rows ever added to the buffer. Row ``i`` is read from index
        ``i % capacity``, so a ring buffer works as long as no unsynced row was overwritten.
        Cost is O(new rows): rows already stored are not touched.
        """
        if not isinstance(n_rows, int | np.integer) or n_rows < self._n_rows:
            raise ValueError(
                f"n_rows = {n_rows!r}; allowed: an int >= rows already stored "
                f"({self._n_rows}); the store is append-only"
            )
        n_rows = int(n_rows)
        capacity = min(np.shape(v)[0] for v in buffer_arrays.values())
        new = n_rows - self._n_rows
        if new == 0:
            return self.manifest()
        if new > capacity:
            raise ValueError(
                f"{new} rows to sync but the buffer holds only {capacity}; rows "
                "were overwritten before they were synced"
            )
        start, stop = self._n_rows % capacity, n_rows % capacity or capacity
        if n_rows <= capacity or start < stop:
            part = {k: v[start:stop] for k, v in buffer_arrays.items()}
        else:  # wrapped around the end of a ring buffer
            part = {
                k: np.concatenate([v[start:capacity], v[:stop]]) for k, v in buffer_arrays.items()
            }
        return self.append(part)

    # -- reading ---------------------------------------------------------------------------
    def _load_chunk(self, c: Mapping[str, Any]) -> dict[str, np.ndarray]:
        self.held.check()
        path = self.directory / c["file"]
        try:
            tree = load_tree(path, expected_digest=c["sha256"])
        except FileNotFoundError as exc:
            raise CheckpointError(
                f"buffer chunk {path} referenced by the checkpoint is missing"
            ) from exc
        if any(np.shape(v)[0] != c["rows"] for v in tree.values()):
            raise CheckpointError(f"buffer chunk {path} does not hold {c['rows']} rows")
        return tree

    def load(
        self,
        n_rows: int | None = None,
        *,
        start: int = 0,
        out: Mapping[str, np.ndarray] | None = None,
    ) -> dict[str, np.ndarray]:
        """Rows ``[start, n_rows)`` (default: all stored) as a dict of arrays.

        With ``out`` (e.g. the replay buffer's preallocated arrays) rows are copied into
        ``out[k][0 : n_rows - start]`` instead of new arrays, avoiding a second copy of P.
        Each chunk read is checked against its manifest digest (``CheckpointError``).
        """
        n_rows = self._n_rows if n_rows is None else n_rows
        if not 0 <= start <= n_rows <= self._n_rows:
            raise ValueError(
                f"rows [{start}, {n_rows}) requested; allowed: 0 <= start <= "
                f"n_rows <= {self._n_rows} (rows stored)"
            )
        if self._columns is None:
            return {}
        total = n_rows - start
        if out is None:
            result = {
                k: np.empty((total, *tail), dtype) for k, (dtype, tail) in self._columns.items()
            }
        else:
            result = dict(out)
            for k in self._columns:
                if k not in result or np.shape(result[k])[0] < total:
                    raise ValueError(f"out[{k!r}] is missing or holds fewer than {total} rows")
        first = 0
        for c in self._chunks:
            last = first + c["rows"]
            lo, hi = max(first, start), min(last, n_rows)
            if lo < hi:
                data = self._load_chunk(c)
                for k in self._columns:
                    result[k][lo - start : hi - start] = data[k][lo - first : hi - first]
            first = last
            if first >= n_rows:
                break
        if out is not None:
            return {k: result[k][:total] for k in self._columns}
        return result

    def verify(self, start: int = 0) -> None:
        """Check the digest of every referenced chunk holding rows at or after ``start``
        (raises ``CheckpointError`` naming the first missing or damaged one)."""
        self.held.check()
        first = 0
        for c in self._chunks:
            first, last = first + c["rows"], first
            if first <= start:
                continue
            path = self.directory / c["file"]
            try:
                digest = verify(path)
            except FileNotFoundError:
                raise CheckpointError(
                    f"buffer chunk {path} (rows from {last}) is missing"
                ) from None
            if digest != c["sha256"]:
                raise CheckpointError(f"buffer chunk {path} is not the file the checkpoint wrote")

    def unreferenced_files(self) -> list[Path]:
        """Chunk files in the directory that the manifest does not reference."""
        known = {c["file"] for c in self._chunks}
        return sorted(
            p for p in self.directory.glob(f"{self.prefix}-*.cosil") if p.name not in known
        )
