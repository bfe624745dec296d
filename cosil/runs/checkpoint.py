"""Checkpoint files: a nested pytree of arrays and scalars in one self-verifying file.

File format (``.cosil``, little-endian)::

    magic    8 bytes  b"COSILCK1"
    hlen     8 bytes  uint64, length of the header
    header   hlen     UTF-8 JSON: {"format": 1, "meta": {...}, "tree": node, "arrays": [...]}
    payload           raw C-order array bytes, each array starting on a 64-byte file offset
    digest  32 bytes  SHA-256 of every byte before it (magic, hlen, header and payload)

The digest sits at the end so it is computed while streaming and also catches truncation and
header damage, not only payload damage. ``arrays`` entries are ``{"dtype": numpy dtype.str,
"shape": [...], "offset": int, "nbytes": int}``; offsets are from the start of the file.

``tree`` is the skeleton of :mod:`cosil.runs.tree` (its node types are listed there). Objects
without a faithful representation (object arrays, structured dtypes, functions, arbitrary
classes) raise ``TypeError`` naming their path in the tree.

Data is data: reading a file never imports a module or calls anything the file names. A
``namedtuple`` node is rebuilt only when its class is in a fixed allow-list (optax's public
optimiser states); array dtypes must be plain numeric ones; anything else in a file, even one
whose digest is intact, raises ``CheckpointError`` naming the file.

:class:`cosil.runs.checkpoints.CheckpointManager` keeps ``checkpoints/ckpt-<step>.cosil``
files in a run directory.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import stat
import struct
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from cosil.runs.atomic import atomic_write, describe_os_error
from cosil.runs.tree import MalformedTree, decode_tree, encode_tree, is_numeric

__all__ = [
    "CheckpointError",
    "generator_from_state",
    "load_tree",
    "read_meta",
    "save_tree",
    "verify",
]

MAGIC = b"COSILCK1"
FORMAT_VERSION = 1
_ALIGN = 64
_DIGEST_LEN = 32
_BLOCK = 1 << 22


class CheckpointError(ValueError):
    """A checkpoint file is corrupt, truncated or not a checkpoint."""


# ---------------------------------------------------------------------------------------------
# Writing and reading files.


def _pad(n: int) -> int:
    return (-n) % _ALIGN


class _HashingWriter:
    def __init__(self, f: BinaryIO) -> None:
        self.f = f
        self.h = hashlib.sha256()
        self.pos = 0

    def write(self, data: Any) -> None:
        self.h.update(data)
        self.f.write(data)
        self.pos += memoryview(data).nbytes


def _as_bytes_view(a: np.ndarray) -> np.ndarray:
    # A uint8 view works for every non-object dtype (memoryview refuses e.g. datetime64).
    return a.reshape(-1).view(np.uint8)


def _build_header(tree: Any, meta: dict[str, Any] | None) -> tuple[bytes, list[np.ndarray]]:
    skeleton, arrays = encode_tree(tree)
    entries = []
    # Offsets depend on the header length, which depends on the offsets: lay out the payload
    # relative to a header slot reserved with generous padding and fix it up once.
    rel = 0
    for a in arrays:
        entries.append(
            {"dtype": a.dtype.str, "shape": list(a.shape), "offset": rel, "nbytes": int(a.nbytes)}
        )
        rel += a.nbytes + _pad(a.nbytes)
    header_obj = {"format": FORMAT_VERSION, "meta": meta or {}, "tree": skeleton, "arrays": entries}
    try:
        draft = json.dumps(header_obj, separators=(",", ":"), allow_nan=False)
    except ValueError as exc:
        raise TypeError(f"checkpoint meta is not JSON-serialisable: {exc}") from exc
    # Payload start: after magic + hlen + header (+ room for offsets growing in digits).
    start = len(MAGIC) + 8 + len(draft) + 24 * (len(entries) + 1)
    start += _pad(start)
    for e in entries:
        e["offset"] += start
    header = json.dumps(header_obj, separators=(",", ":")).encode()
    if len(header) > start - len(MAGIC) - 8:  # cannot happen: 24 spare bytes per offset
        raise RuntimeError("checkpoint header outgrew its reserved slot")
    header += b" " * (start - len(MAGIC) - 8 - len(header))  # JSON allows trailing spaces
    return header, arrays


def save_tree(
    path: str | os.PathLike[str],
    tree: Any,
    *,
    meta: dict[str, Any] | None = None,
    dir_fd: int | None = None,
) -> str:
    """Atomically write ``tree`` to ``path``; returns the file's SHA-256 hex digest.

    ``meta`` is a small JSON-able dict readable without loading the arrays (``read_meta``).
    ``dir_fd``: the directory held open to write in (see :func:`atomic_write`).
    """
    header, arrays = _build_header(tree, meta)

    def write(f: BinaryIO) -> str:
        w = _HashingWriter(f)
        w.write(MAGIC)
        w.write(struct.pack("<Q", len(header)))
        w.write(header)
        for a in arrays:
            u8 = _as_bytes_view(a)
            w.write(u8)
            pad = _pad(u8.nbytes)
            if pad:
                w.write(b"\0" * pad)
        digest = w.h.digest()
        f.write(digest)
        return digest.hex()

    return atomic_write(path, write, dir_fd=dir_fd)


def _read_header(f: BinaryIO, path: Path) -> tuple[dict[str, Any], int]:
    head = f.read(len(MAGIC) + 8)
    if len(head) < len(MAGIC) + 8 or head[: len(MAGIC)] != MAGIC:
        raise CheckpointError(f"{path} is not a cosil checkpoint (bad magic or truncated)")
    (hlen,) = struct.unpack("<Q", head[len(MAGIC) :])
    size = os.fstat(f.fileno()).st_size
    if len(MAGIC) + 8 + hlen + _DIGEST_LEN > size:
        raise CheckpointError(f"{path} is truncated (header claims {hlen} bytes)")
    raw = f.read(hlen)
    try:
        header = json.loads(raw)
    except (ValueError, RecursionError) as exc:  # a 5000-digit integer is a ValueError too
        raise CheckpointError(f"{path} has a damaged header: {str(exc)[:200]}") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT_VERSION:
        raise CheckpointError(
            f"{path}: unsupported checkpoint format "
            f"{header.get('format') if isinstance(header, dict) else '?'}"
        )
    return header, size


def _open(path: Path, dir_fd: int | None = None) -> BinaryIO:
    """``path`` opened for reading: a regular file, never through a link, never blocking
    (a FIFO planted under a checkpoint's name would hang ``open``). With ``dir_fd``, the file
    named ``path.name`` in that open directory (no path is looked up again)."""
    flags = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
    try:
        fd = os.open(path if dir_fd is None else path.name, flags, dir_fd=dir_fd)
    except FileNotFoundError:
        raise
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise CheckpointError(
                f"{path} is a symbolic link (cosil never reads a run's files through links)"
            ) from exc
        raise CheckpointError(f"cannot read {path}: {describe_os_error(exc)}") from exc
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise CheckpointError(f"{path} is not a regular file")
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")


def _file_digest(f: BinaryIO, size: int) -> tuple[bytes, bytes]:
    """(computed digest of the body, stored trailer digest)."""
    f.seek(0)
    h = hashlib.sha256()
    remaining = size - _DIGEST_LEN
    while remaining > 0:
        block = f.read(min(_BLOCK, remaining))
        if not block:
            break
        h.update(block)
        remaining -= len(block)
    return h.digest(), f.read(_DIGEST_LEN)


def verify(path: str | os.PathLike[str]) -> str:
    """Check ``path``'s digest without decoding it; returns the hex digest.

    Raises ``CheckpointError`` if the file is damaged and ``FileNotFoundError`` if absent.
    """
    path = Path(path)
    with _open(path) as f:
        _, size = _read_header(f, path)
        computed, stored = _file_digest(f, size)
    if computed != stored:
        raise CheckpointError(f"{path} failed its SHA-256 check (file is corrupt or truncated)")
    return computed.hex()


def read_meta(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``meta`` dict of a checkpoint (header only; not verified against the digest)."""
    path = Path(path)
    with _open(path) as f:
        header, _ = _read_header(f, path)
    return header["meta"]


def load_tree(
    path: str | os.PathLike[str],
    *,
    expected_digest: str | None = None,
    with_meta: bool = False,
    dir_fd: int | None = None,
) -> Any:
    """Read and verify a checkpoint; returns the tree (or ``(tree, meta)`` with ``with_meta``).

    The whole file is read into one buffer, hashed, and arrays are writable views into it (no
    second copy). ``expected_digest`` additionally pins the exact file (used for chunks).
    ``dir_fd``: an open directory holding the file ``path.name`` (``path`` names it in errors).
    """
    path = Path(path)
    with _open(path, dir_fd) as f:
        header, size = _read_header(f, path)
        if size > _expected_size(header, f.tell(), path) + _ALIGN + _DIGEST_LEN:
            raise CheckpointError(f"{path} is larger than the arrays its header lists")
        try:
            buf = np.empty(size, np.uint8)
        except MemoryError:
            raise CheckpointError(f"{path} ({size} bytes) does not fit in memory") from None
        f.seek(0)
        got = f.readinto(memoryview(buf))
    if got != size:
        raise CheckpointError(f"{path} changed size while being read")
    body = memoryview(buf)[: size - _DIGEST_LEN]
    computed = hashlib.sha256(body).digest()
    if computed != buf[size - _DIGEST_LEN :].tobytes():
        raise CheckpointError(f"{path} failed its SHA-256 check (file is corrupt or truncated)")
    if expected_digest is not None and computed.hex() != expected_digest:
        raise CheckpointError(
            f"{path} is intact but is not the file the manifest references "
            f"(digest {computed.hex()[:12]}, expected {expected_digest[:12]})"
        )
    try:
        arrays = _arrays(header.get("arrays"), buf, size)
        tree = decode_tree(header.get("tree"), arrays)
    except Exception as exc:  # noqa: BLE001 - any malformed content is the file's fault
        raise CheckpointError(f"{path} holds a malformed tree: {exc}") from None
    return (tree, header.get("meta")) if with_meta else tree


def _expected_size(header: dict[str, Any], header_end: int, path: Path) -> int:
    """Where the header or its last array ends (the digest follows): bounds what is read."""
    entries = header.get("arrays")
    ends = [header_end]
    for e in entries if isinstance(entries, list) else []:
        off, n = (e.get("offset"), e.get("nbytes")) if isinstance(e, dict) else (None, None)
        if type(off) is not int or type(n) is not int or not 0 <= off < _BIG or not 0 <= n < _BIG:
            raise CheckpointError(f"{path} holds a malformed array entry: {str(e)[:80]}")
        ends.append(off + n)
    return max(ends)


_BIG = 1 << 62  # no file offset, size or array side is this large


def _arrays(entries: Any, buf: np.ndarray, size: int) -> list[np.ndarray]:
    """Views into ``buf`` for the header's array entries, each checked against the file."""
    if not isinstance(entries, list):
        raise MalformedTree("the header has no list of arrays")
    arrays = []
    for e in entries:
        dtype = np.dtype(str(e["dtype"]))
        if not is_numeric(dtype):
            raise MalformedTree(f"array dtype {dtype} is not allowed (plain numeric dtypes only)")
        off, n, shape = e["offset"], e["nbytes"], tuple(e["shape"])
        if len(shape) > 32 or not all(type(v) is int and 0 <= v < _BIG for v in (off, n, *shape)):
            raise MalformedTree(f"array entry {str(e)[:80]} has a non-integer or negative field")
        if off + n > size - _DIGEST_LEN or n != int(np.prod(shape)) * dtype.itemsize:
            raise MalformedTree(f"array entry {str(e)[:80]} does not fit the file")
        arrays.append(buf[off : off + n].view(dtype).reshape(shape))
    return arrays


_KNOWN_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "SFC64", "Philox")


def generator_from_state(state: dict[str, Any]) -> np.random.Generator:
    """Rebuild a ``numpy.random.Generator`` from a saved ``gen.bit_generator.state`` dict."""
    name = state.get("bit_generator") if isinstance(state, dict) else None
    if name not in _KNOWN_BIT_GENERATORS:
        raise ValueError(f"state['bit_generator'] = {name!r}; allowed: {_KNOWN_BIT_GENERATORS}")
    bitgen = getattr(np.random, name)()
    bitgen.state = state
    return np.random.Generator(bitgen)
