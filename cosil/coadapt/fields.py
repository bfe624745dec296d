"""Flat names for a nested config: one name per leaf field, derived from the declarations.

A config is a frozen dataclass whose fields are *leaves* (values) or *groups* (nested config
dataclasses, e.g. ``SACConfig``). Each leaf has exactly one flat name: its group prefixes
followed by its own name. The flat names are the command-line flags, the keys of
``make_config(**overrides)`` and the presets, and the keys of ``config.json``.

Field metadata (all optional except ``help`` on a leaf):

* ``help``: what the field means (the flag's help text).
* ``name``: the leaf's name within its group's prefix, instead of the field's name.
* ``prefix``: on a group, what its leaves' flat names start with (default: ``<field>_``).
* ``expert``, ``bootstrap``: whether the cached expert demonstrations / the shared bootstrap
  designs depend on the field (their cache keys); a leaf without them takes its group's.
* ``range``: a :class:`cosil.ranges.Range`, the allowed values of a numeric leaf, checked by
  the component itself and, by flat name, by :mod:`cosil.coadapt.validate`; a numeric leaf
  without one is refused here.
* ``choices``: the allowed values of a leaf whose set is known only at run time (the registered
  optimisers); a ``Literal`` type says the same for a fixed set.
* ``derived``: the value is set from something else (an env size, another field), so it is
  no config entry.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import numbers
import types
import typing
from dataclasses import dataclass
from functools import partial
from typing import Any, Literal

from cosil.ranges import Range


@dataclass(frozen=True)
class Leaf:
    """One leaf field of a nested config."""

    name: str  #: its flat name
    path: tuple[str, ...]  #: attribute names from the root config to the field
    kind: Any  #: its resolved type
    default: Any
    help: str
    expert: bool | None  #: whether the expert's cache key holds it (None: undeclared)
    bootstrap: bool | None  #: whether the bootstrap's cache key holds it (None: undeclared)
    range: Range | None = None  #: the allowed values of a numeric leaf
    allowed: tuple[Any, ...] | None = None  #: metadata ``choices``

    def get(self, config: Any) -> Any:
        for attr in self.path:
            config = getattr(config, attr)
        return config

    @property
    def choices(self) -> tuple[Any, ...] | None:
        """The allowed values (metadata ``choices`` or a ``Literal`` type; None: any value of
        its type)."""
        if self.allowed is not None:
            return self.allowed
        base = optional_base(self.kind)
        return typing.get_args(base) if typing.get_origin(base) is Literal else None


def optional_base(kind: Any) -> Any:
    """``X`` for ``X | None``, else ``kind``."""
    if isinstance(kind, types.UnionType) or typing.get_origin(kind) is typing.Union:
        args = [a for a in typing.get_args(kind) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return kind


def is_optional(kind: Any) -> bool:
    return optional_base(kind) is not kind


def _is_group(kind: Any) -> bool:
    return isinstance(kind, type) and dataclasses.is_dataclass(kind)


def _default(f: dataclasses.Field) -> Any:
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


@functools.cache
def leaves(cls: type) -> tuple[Leaf, ...]:
    """Every leaf of ``cls`` (nested groups included), in declaration order; raises if two
    leaves share a flat name or a leaf has no help."""
    found = _leaves(cls, None, "", (), None, None)
    seen: dict[str, Leaf] = {}
    for leaf in found:
        if leaf.name in seen:
            raise TypeError(f"flat name {leaf.name!r} is declared twice in {cls.__name__}")
        seen[leaf.name] = leaf
    return found


def _leaves(
    cls: type,
    base: Any,
    prefix: str,
    path: tuple[str, ...],
    expert: bool | None,
    bootstrap: bool | None,
) -> tuple[Leaf, ...]:
    hints = typing.get_type_hints(cls)
    out: list[Leaf] = []
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if meta.get("derived"):
            continue
        default = _default(f) if base is None else getattr(base, f.name)
        deps = meta.get("expert", expert), meta.get("bootstrap", bootstrap)
        if _is_group(hints[f.name]):
            sub = prefix + meta.get("prefix", f.name + "_")
            out += _leaves(hints[f.name], default, sub, (*path, f.name), *deps)
            continue
        if "help" not in meta:
            raise TypeError(f"{cls.__name__}.{f.name} has no help text in its metadata")
        if "range" not in meta and is_numeric(hints[f.name]):
            raise TypeError(
                f"{cls.__name__}.{f.name} declares no range in its metadata (cosil.ranges)"
            )
        name = prefix + meta.get("name", f.name)
        kind, help = hints[f.name], meta["help"]
        extra = meta.get("range"), meta.get("choices")
        out.append(Leaf(name, (*path, f.name), kind, default, help, *deps, *extra))
    return tuple(out)


def is_numeric(kind: Any) -> bool:
    """An int or float leaf, optional or a tuple of them (bool is no number here)."""
    base = optional_base(kind)
    if typing.get_origin(base) is tuple:
        base = typing.get_args(base)[0]
    return base in (int, float)


def dependent(cls: type, kind: str) -> tuple[str, ...]:
    """The flat names of ``cls``'s leaves that declare (metadata ``kind``: ``"expert"`` or
    ``"bootstrap"``) that the cached part depends on; raises if a leaf declares nothing."""
    names = []
    for leaf in leaves(cls):
        depends = getattr(leaf, kind)
        if depends is None:
            raise TypeError(f"config field {leaf.name} does not declare whether {kind} uses it")
        if depends:
            names.append(leaf.name)
    return tuple(names)


def flatten(config: Any) -> dict[str, Any]:
    """``{flat name: value}`` of every leaf of ``config``."""
    return {leaf.name: leaf.get(config) for leaf in leaves(type(config))}


def cast(cls: type, values: dict[str, Any]) -> dict[str, Any]:
    """``values`` with JSON lists made tuples where the leaf holds a tuple; raises
    ``ValueError`` naming unknown keys and listing the allowed ones."""
    named = {leaf.name: leaf for leaf in leaves(cls)}
    unknown = sorted(set(values) - set(named))
    if unknown:
        near = {k: difflib.get_close_matches(k, named, n=1) for k in unknown}
        hints = [f"{k!r}: did you mean {m[0]!r}?" for k, m in near.items() if m]
        hint = f" ({'; '.join(hints)})" if hints else ""
        raise ValueError(f"unknown config fields {unknown}{hint}; allowed: {list(named)}")
    return {name: _cast(named[name], value) for name, value in values.items()}


def unflatten(cls: type, values: dict[str, Any]) -> Any:
    """An instance of ``cls`` with the leaves named in ``values`` set, the rest at their
    defaults (see :func:`cast` for what is rejected)."""
    by_path = {leaf.path: leaf for leaf in leaves(cls)}
    return _build(cls, None, (), cast(cls, values), by_path)


def _build(cls: type, base: Any, path: tuple, values: dict, by_path: dict) -> Any:
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.metadata.get("derived"):
            continue
        if _is_group(hints[f.name]):
            default = _default(f) if base is None else getattr(base, f.name)
            kwargs[f.name] = _build(hints[f.name], default, (*path, f.name), values, by_path)
            continue
        leaf = by_path[(*path, f.name)]
        if leaf.name in values:
            kwargs[f.name] = values[leaf.name]
    return cls(**kwargs) if base is None else dataclasses.replace(base, **kwargs)


def _cast(leaf: Leaf, value: Any) -> Any:
    """JSON gives lists where the field holds a tuple (of tuples)."""
    return _as_tuple(optional_base(leaf.kind), value)


def _as_tuple(kind: Any, value: Any) -> Any:
    parts = _tuple_parts(kind)
    if parts is None or not isinstance(value, list | tuple):
        return value
    item = parts[0][0]
    if _tuple_parts(item) is None:  # a flat tuple: its values as they are
        return tuple(value)
    return tuple(_as_tuple(item, v) for v in value)


@functools.cache
def _tuple_parts(kind: Any) -> tuple[tuple[Any, ...], bool] | None:
    """``(args, nested)`` of a tuple type (``nested``: its items are tuples), None for any
    other type; cached, as a design sequence asks it once per design."""
    if typing.get_origin(kind) is not tuple:
        return None
    args = typing.get_args(kind)
    return args, typing.get_origin(args[0]) is tuple


def is_nested_tuple(kind: Any) -> bool:
    """Whether ``kind`` is a tuple of tuples (e.g. a sequence of design vectors)."""
    kind = optional_base(kind)
    args = typing.get_args(kind) if typing.get_origin(kind) is tuple else ()
    return bool(args) and typing.get_origin(args[0]) is tuple


def type_error(leaf: Leaf, value: Any) -> str | None:
    """Why ``value`` is not a value of ``leaf``'s type (None: it is)."""
    kind = optional_base(leaf.kind)
    if value is None:
        return None if is_optional(leaf.kind) else "it must not be None"
    if leaf.choices is not None:
        return None if value in leaf.choices else f"choose one of {list(leaf.choices)}"
    return _kind_error(kind, value)


def _kind_error(kind: Any, value: Any) -> str | None:
    parts = _tuple_parts(kind)
    if parts is not None:
        args, nested = parts
        item = args[0]
        if not isinstance(value, tuple | list):
            return f"it must be a sequence of {_kind_name(item)}"
        if nested:
            inner = next((e for e in map(partial(_kind_error, item), value) if e), None)
            return None if inner is None else f"each entry: {inner}"
        if not all(_is(v, item) for v in value):
            return f"it must be a sequence of {item.__name__}"
        if args[-1] is not Ellipsis and len(value) != len(args):
            return f"it must hold {len(args)} values"
        return None
    return None if _is(value, kind) else f"it must be of type {kind.__name__}"


def _kind_name(kind: Any) -> str:
    return "sequences" if typing.get_origin(kind) is tuple else kind.__name__


def _is(value: Any, kind: type) -> bool:
    if type(value) is kind or (kind is float and type(value) is int):
        return True  # the common case, without an abstract-class check
    if kind in (int, float):  # numpy scalars too; a bool is no number here
        number = numbers.Integral if kind is int else numbers.Real
        return isinstance(value, number) and not isinstance(value, bool)
    return isinstance(value, kind)
