"""Config-field flags: one ``--flag`` per field of :class:`CoDesignConfig`, documented from it."""

from __future__ import annotations

import argparse


def config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per config field (``--episodes-per-design 50``), documented from the field."""
    import dataclasses
    import typing

    from cosil.coadapt.config import CoDesignConfig

    hints = typing.get_type_hints(CoDesignConfig)
    group = parser.add_argument_group("config fields (defaults: the chosen preset)")
    for f in dataclasses.fields(CoDesignConfig):
        if f.name in ("robot", "method", "seed", "preset"):
            continue
        flag = "--" + f.name.replace("_", "-")
        kind, help_text = hints[f.name], f.metadata["help"]
        if kind is bool:
            group.add_argument(flag, action=argparse.BooleanOptionalAction, help=help_text)
        elif typing.get_origin(kind) is tuple:
            item = typing.get_args(kind)[0]
            group.add_argument(
                flag, type=item, nargs="+", metavar=item.__name__.upper(), help=help_text
            )
        else:
            group.add_argument(flag, type=kind, metavar=kind.__name__.upper(), help=help_text)


def config_overrides(args: argparse.Namespace) -> dict:
    import dataclasses

    from cosil.coadapt.config import CoDesignConfig

    names = {f.name for f in dataclasses.fields(CoDesignConfig)} - {
        "robot",
        "method",
        "seed",
        "preset",
    }
    return {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}
