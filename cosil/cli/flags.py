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


#: The resolved config's flat values that ``--help`` shows as each field's default, and for
#: what (``walker, method cosil, preset paper``); set by :func:`show_defaults` before the
#: parser is built, else the help says how to see them.
_SHOWN: dict[str, Any] = {}

_WHERE = (
    "An unset field takes its value from the layers: the robot's paper settings, the method, "
    "the size preset, then --config FILE. `cosil train ROBOT [--method M] [--preset P] --help` "
    "shows each field's value for that choice; `... --print-config` prints them all, as "
    "config.json would hold them."
)


def config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per config leaf; an unset flag leaves the preset's value."""
    from cosil.coadapt.config import CoDesignConfig
    from cosil.coadapt.fields import is_nested_tuple, leaves

    values, what = _SHOWN.get("values", {}), _SHOWN.get("what")
    title = f"config fields (defaults: {what})" if what else "config fields"
    group = parser.add_argument_group(title, None if what else _WHERE)
    for leaf in leaves(CoDesignConfig):
        if leaf.name not in OWN_ARGUMENTS and not is_nested_tuple(leaf.kind):
            flag = "--" + leaf.name.replace("_", "-")
            kind = _kind(leaf)
            if leaf.name in values:
                kind["help"] = f"{kind['help']} (default {_shown(values[leaf.name])})"
            group.add_argument(flag, dest=leaf.name, default=argparse.SUPPRESS, **kind)


def show_defaults(argv: list[str] | None) -> None:
    """Before ``cosil train ... --help`` builds its parser: resolve the config of the robot,
    method, preset and ``--config`` file on the command line ``argv`` (the words after
    ``train``), so that each field's help shows its default for that choice. Nothing is shown
    where they do not resolve (no robot yet), or for ``argv=None`` (any other command)."""
    from cosil.cli.config_file import resolve_config

    _SHOWN.clear()
    if argv is None:
        return

    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("robot", nargs="?")
    for name in ("--method", "--preset", "--config"):
        pre.add_argument(name)
    known, _ = pre.parse_known_args(argv)
    own = {k: getattr(known, k) for k in ("robot", "method", "preset") if getattr(known, k)}
    try:
        config = resolve_config(known.config, own, {})
    except (ValueError, OSError):
        return  # the help then says where the defaults come from
    _SHOWN["values"] = config.to_dict()
    _SHOWN["what"] = f"{config.robot}, method {config.method}, preset {config.preset}"


def _shown(value: Any) -> str:
    if isinstance(value, list | tuple):
        text = " ".join(map(str, value)) if value else "(empty)"
    else:
        text = "none" if value is None else str(value)
    return text.replace("%", "%%")  # argparse formats help strings with %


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
