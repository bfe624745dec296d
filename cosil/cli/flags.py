"""Config-field flags: one ``--flag`` per leaf of :class:`CoDesignConfig`, named by its flat name
and documented from its declaration (``--pso-particles 200``, ``--no-update-demos``)."""

from __future__ import annotations

import argparse
import typing
from collections.abc import Callable
from typing import Any

#: Set by the train and sweep commands' own arguments (the sequences of designs, from a file:
#: ``cosil train --design-sequence FILE``).
OWN_ARGUMENTS = ("robot", "method", "seed", "preset")


def config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per config leaf; an unset flag leaves the preset's value."""
    from cosil.coadapt.config import CoDesignConfig
    from cosil.coadapt.fields import is_nested_tuple, leaves

    group = parser.add_argument_group("config fields (defaults: the chosen preset)")
    for leaf in leaves(CoDesignConfig):
        if leaf.name not in OWN_ARGUMENTS and not is_nested_tuple(leaf.kind):
            flag = "--" + leaf.name.replace("_", "-")
            group.add_argument(flag, dest=leaf.name, default=argparse.SUPPRESS, **_kind(leaf))


def _kind(leaf: Any) -> dict[str, Any]:
    """The ``add_argument`` options that parse ``leaf``'s type."""
    from cosil.coadapt.fields import is_optional, optional_base

    kind = optional_base(leaf.kind)
    if kind is bool:
        return {"action": argparse.BooleanOptionalAction, "help": leaf.help}
    if leaf.choices is not None:
        return {"choices": leaf.choices, "help": leaf.help}
    nargs: int | str | None = None
    if typing.get_origin(kind) is tuple:
        args = typing.get_args(kind)
        kind, nargs = args[0], "+" if args[-1] is Ellipsis else len(args)
    metavar = kind.__name__.upper()
    parse: Callable[[str], Any] = kind
    if is_optional(leaf.kind):
        parse, metavar = _or_none(kind), f"{metavar}|none"
    return {"type": parse, "nargs": nargs, "metavar": metavar, "help": leaf.help}


def _or_none(kind: Callable[[str], Any]) -> Callable[[str], Any]:
    """A parser of ``kind`` that reads ``none`` as None."""

    def parse(text: str) -> Any:
        if text.lower() == "none":
            return None
        try:
            return kind(text)
        except ValueError:
            name = getattr(kind, "__name__", "value")
            article = "an" if name[:1] in "aeiou" else "a"
            raise argparse.ArgumentTypeError(
                f"{text!r}; allowed: {article} {name} or none"
            ) from None

    return parse


def config_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The flat config values the user set by flags."""
    from cosil.coadapt.config import CoDesignConfig
    from cosil.coadapt.fields import leaves

    names = [leaf.name for leaf in leaves(CoDesignConfig) if leaf.name not in OWN_ARGUMENTS]
    return {name: getattr(args, name) for name in names if hasattr(args, name)}
