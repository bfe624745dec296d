"""``cosil train --config FILE``: a config file (a run's ``config.json``, or JSON or TOML written
by hand) as the base of a run, the command line's flags on top.

The file holds flat config names (``lr``, ``pso_particles``, as in ``config.json``); it is data,
parsed as JSON or TOML and never executed. Fields it leaves out take the preset's value, as
unset flags do; a flag wins over the file, field by field. A run's ``config.json`` sets every
field, so a flag on top of one changes exactly that field. TOML has no null: a field that is to
be ``none`` (``grad_clip_norm``) is set in JSON (``null``) or by its flag (``none``).
"""

from __future__ import annotations

import json
import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.fields import cast, leaves, type_error
from cosil.coadapt.presets import make_config

#: A config file is a few kilobytes; anything far larger is no config.
MAX_BYTES = 1 << 20
#: The fields ``make_config`` takes as arguments rather than as overrides.
OWN = ("robot", "method", "preset", "seed")


def read_config_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The flat ``{name: value}`` of a JSON (or ``.toml``) config file; raises ``ValueError``
    naming the file and, for a bad entry, the field, its value and what is allowed."""
    path = Path(path)
    values = _parse(path, _read(path))
    if not isinstance(values, dict):
        raise ValueError(f"{path} holds {type(values).__name__}; allowed: an object of fields")
    try:
        values = cast(CoDesignConfig, values)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    for leaf in leaves(CoDesignConfig):
        if leaf.name in values:
            reason = type_error(leaf, values[leaf.name])
            if reason is not None:
                raise ValueError(
                    f"{path}: {leaf.name} = {values[leaf.name]!r} is not allowed; {reason}"
                )
    return values


def _read(path: Path) -> bytes:
    """The bytes of a regular file of at most ``MAX_BYTES`` (never blocks on a FIFO or device)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise ValueError(f"--config {path}: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ValueError(f"--config {path} is not a regular file")
        if info.st_size > MAX_BYTES:
            raise ValueError(f"--config {path} is {info.st_size} bytes; allowed: {MAX_BYTES}")
        with os.fdopen(fd, "rb", closefd=False) as f:
            return f.read(MAX_BYTES + 1)
    finally:
        os.close(fd)


def _parse(path: Path, data: bytes) -> Any:
    try:
        text = data.decode("utf-8")
        return tomllib.loads(text) if path.suffix.lower() == ".toml" else json.loads(text)
    except (UnicodeDecodeError, json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        kind = "TOML" if path.suffix.lower() == ".toml" else "JSON"
        raise ValueError(f"--config {path} is not valid {kind}: {exc}") from None
    except RecursionError:
        raise ValueError(f"--config {path} is nested too deeply") from None


def resolve_config(
    path: str | os.PathLike[str] | None, own: dict[str, Any], fields: dict[str, Any]
) -> CoDesignConfig:
    """The config of the file at ``path`` (None: none), with the ``own`` arguments (robot,
    method, preset, seed) and the field flags set on the command line on top.

    Built from the file alone first, so that an error there names the file."""
    base = read_config_file(path) if path is not None else {}
    if path is not None:
        try:
            _make({"robot": own.get("robot")} | base)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None
    return _make(base | own | fields)


def _make(values: dict[str, Any]) -> CoDesignConfig:
    values = dict(values)
    if values.get("robot") is None:
        raise ValueError("robot is not given; name it (cosil train ROBOT) or set it in --config")
    args = {name: values.pop(name) for name in OWN if name in values}
    return make_config(**args, **values)
