"""``cosil train --config FILE``: a config file (a run's ``config.json``, or JSON or TOML written
by hand) as the base of a run, the command line on top.

The file holds flat config names (``lr``, ``pso_particles``, as in ``config.json``); it is data,
parsed as JSON or TOML and never executed. It is resolved in three steps:

1. The file alone: the fields it sets over the presets of its own ``robot``, ``method``,
   ``preset`` and ``reward_scale`` (fields it leaves out take their preset's value). An error
   here names the file. ``cache_dir`` is not taken from the file: it is a path of the machine
   that ran it, not part of the experiment (``--cache-dir`` sets it; else the default cache).
2. Rebase: where the command line names a robot, method, preset or reward scale other than the
   file's, every field on which the presets of the file's layers and of the new ones differ
   takes the new preset's value (``--method coadapt`` sets omega 0, ``--preset smoke`` the
   smoke sizes); every other field keeps the file's value (its customisations, ``lr``, survive).
   See :func:`cosil.coadapt.presets.rebase`.
3. Flags win over both, field by field: on a run's ``config.json`` (which sets every field) a
   field flag changes exactly that field. ``omega_opt`` follows ``--omega`` unless
   ``--omega-opt`` is given too or the file sets ``omega_opt`` apart from its ``omega``.

TOML has no null: a field that is to be ``none`` (``grad_clip_norm``) is set in JSON (``null``)
or by its flag (``none``).
"""

from __future__ import annotations

import json
import os
import stat
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.fields import cast, leaves, type_error
from cosil.coadapt.presets import LAYERS, make_config, rebase

#: A config file is a few kilobytes; anything far larger is no config.
MAX_BYTES = 1 << 20
#: The fields ``make_config`` takes as arguments rather than as overrides.
OWN = ("robot", "method", "preset", "seed")
#: Fields that describe the machine a run ran on, not the experiment: never taken from a file.
MACHINE_FIELDS = ("cache_dir",)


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
        suffix = path.suffix.lower()
        kind = "TOML" if suffix == ".toml" else "JSON"
        also = "" if suffix in (".toml", ".json") else " (a .toml file is read as TOML)"
        raise ValueError(f"--config {path} is not valid {kind}{also}: {exc}") from None
    except RecursionError:
        raise ValueError(f"--config {path} is nested too deeply") from None


def resolve_config(
    path: str | os.PathLike[str] | None,
    own: dict[str, Any],
    fields: dict[str, Any],
    *,
    sequence_file: str | os.PathLike[str] | None = None,
    note: Callable[[str], None] | None = None,
) -> CoDesignConfig:
    """The config of the file at ``path`` (None: none), rebased onto the ``own`` arguments
    (robot, method, preset, seed) and the field flags set on the command line, those on top
    (the module's docstring says how).

    ``sequence_file``: a designs.jsonl whose designs after the bootstrap are replayed
    (``design_sequence``); ``designs`` defaults to their number unless a flag or the file sets
    it. ``note`` is told, once the config is valid, what was decided for the user."""
    notes: list[str] = []
    fields = dict(fields)
    base: dict[str, Any] = {}  # what the file sets
    file_values: dict[str, Any] = {}  # every field of the file's config
    if path is not None:
        base, file_values = _file_fields(path, own, fields, notes)
    if sequence_file is not None:
        fields |= _replayed(sequence_file, "designs" in fields or "designs" in base, notes)
    if path is None:
        values, build = own | fields, _make
    else:
        values, build = _rebased(path, file_values, own, fields, notes), CoDesignConfig.from_dict
    if sequence_file is not None:
        _check_count(sequence_file, len(fields["design_sequence"]), values["designs"])
    try:
        config = build(values)
    except ValueError as exc:
        if sequence_file is None or not str(exc).startswith("design_sequence"):
            raise
        raise ValueError(f"--design-sequence {sequence_file}: {exc}") from None
    for message in notes if note is not None else ():
        note(message)
    return config


def _file_fields(
    path: str | os.PathLike[str], own: dict[str, Any], fields: dict[str, Any], notes: list[str]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The fields the file sets but its machine's, and every field of the file's config alone
    (checked first, so that an error names the file)."""
    base = read_config_file(path)
    for name in MACHINE_FIELDS:
        value = base.pop(name, None)
        if value and name not in fields:
            flag = "--" + name.replace("_", "-")
            notes.append(
                f"{path}: {name} {value!r} is not used (a path of the machine that ran it); "
                f"the default applies ({flag} sets one)"
            )
    try:
        return base, _make({"robot": own.get("robot")} | base).to_dict()
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def _rebased(
    path: str | os.PathLike[str],
    file_values: dict[str, Any],
    own: dict[str, Any],
    fields: dict[str, Any],
    notes: list[str],
) -> dict[str, Any]:
    """The flat values of the file's config rebased onto the command line's layers, its flags
    on top."""
    given = own | fields
    layers = {name: given[name] for name in LAYERS if name in given}
    values = rebase(file_values, **layers)
    changed = [name for name in values if values[name] != file_values[name]]
    if changed:
        moves = ", ".join(f"{n} {file_values[n]} -> {values[n]}" for n in LAYERS if n in changed)
        rest = [name for name in changed if name not in LAYERS]
        named = ", ".join(rest) or "no other field"
        notes.append(f"{path} rebased ({moves}): {named} take the new presets' values")
    follows = values["omega_opt"] == values["omega"]  # else the file set it apart on purpose
    values |= given
    if "omega" in fields and "omega_opt" not in fields and follows:
        values["omega_opt"] = fields["omega"]
    return values


def _replayed(
    sequence_file: str | os.PathLike[str], designs_set: bool, notes: list[str]
) -> dict[str, Any]:
    """The fields of replaying ``sequence_file``: its designs, and their number as ``designs``
    unless a flag or the file sets it."""
    from cosil.runs.replay import read_design_sequence

    sequence = read_design_sequence(sequence_file)
    if designs_set:
        return {"design_sequence": sequence}
    notes.append(
        f"designs = {len(sequence)}: the designs {sequence_file} holds after the bootstrap "
        "(--designs N replays the first N)"
    )
    return {"design_sequence": sequence, "designs": len(sequence)}


def _check_count(sequence_file: str | os.PathLike[str], held: int, designs: Any) -> None:
    if isinstance(designs, int) and held < designs:
        raise ValueError(
            f"--design-sequence {sequence_file} holds {held} design{'s' * (held != 1)} after "
            f"the bootstrap; designs = {designs} needs {designs} (pass --designs {held} or fewer)"
        )


def _make(values: dict[str, Any]) -> CoDesignConfig:
    values = dict(values)
    if values.get("robot") is None:
        raise ValueError("robot is not given; name it (cosil train ROBOT) or set it in --config")
    args = {name: values.pop(name) for name in OWN if name in values}
    return make_config(**args, **values)
