"""How methods look in every figure and table: a fixed colour, label and order per method (a
variant of a method, ``coadapt[optimiser=random]``, is labelled by its method and what it
changes, and follows its method)."""

from __future__ import annotations

import contextlib
import contextvars
import zlib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from types import MappingProxyType
from typing import Any

from matplotlib.colors import to_rgb

from cosil.analysis.variants import base_method, variant_text

__all__ = [
    "LABELS", "PALETTE", "colours_for", "legend_below", "mark_colour", "method_color",
    "method_label", "ordered_methods",
]  # fmt: skip

#: Fixed colour per method, as in the paper's figures (CoSIL orange, Co-Adaptation blue, COIL
#: black).
PALETTE: dict[str, str] = {
    "cosil": "#ff7f0e",
    "cosil-no-update": "#2ca02c",
    "coadapt": "#1f77b4",
    "coil": "#000000",
}
LABELS: dict[str, str] = {
    "cosil": "CoSIL",
    "cosil-no-update": "CoSIL (no update)",
    "coadapt": "Co-Adaptation (r_RL only)",
    "coil": "COIL (r_IL only)",
}
# Other methods (variants included) take these in order inside a report (colours_for), so no
# two of its first 15 share one; outside a report, by their name's hash. (tab20 without the
# four above.)
_EXTRA_COLOURS = (
    "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#aec7e8",
    "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#9edae5",
)  # fmt: skip


def method_color(method: str) -> str:
    """The method's colour: fixed for the paper's four; for any other (a variant too) its
    place among the report's methods (:func:`colours_for`), else stable by name."""
    if method in PALETTE:
        return PALETTE[method]
    assigned = _ASSIGNED.get()
    if method in assigned:
        return assigned[method]
    return _EXTRA_COLOURS[zlib.crc32(method.encode()) % len(_EXTRA_COLOURS)]


_ASSIGNED: contextvars.ContextVar[Mapping[str, str]] = contextvars.ContextVar(
    "cosil_method_colours", default=MappingProxyType({})
)


@contextlib.contextmanager
def colours_for(methods: Iterable[str]) -> Iterator[None]:
    """Inside, the methods beyond the paper's four take the extra colours in their report
    order (``ordered_methods``), so every figure of one report colours a variant alike and no
    two share a colour (until there are more than 15)."""
    extra = [m for m in ordered_methods(list(methods)) if m not in PALETTE]
    colours = {m: _EXTRA_COLOURS[i % len(_EXTRA_COLOURS)] for i, m in enumerate(extra)}
    token = _ASSIGNED.set(colours)
    try:
        yield
    finally:
        _ASSIGNED.reset(token)


def method_label(method: str) -> str:
    """``CoSIL``; a variant ``CoSIL, omega_opt=0.0``."""
    base, change = base_method(method), variant_text(method)
    label = LABELS.get(base, base)
    return f"{label}, {change}" if change else label


def ordered_methods(methods: Sequence[str]) -> list[str]:
    """The paper's methods first in a fixed order, then any others alphabetically; each
    method's variants right after it."""
    known = list(PALETTE)

    def key(m: str) -> tuple[int, str, bool, str]:
        base = base_method(m)
        rank = known.index(base) if base in known else len(known)
        return rank, base, m != base, m

    return sorted(dict.fromkeys(methods), key=key)


def mark_colour(fill: str, alpha: float = 1.0) -> str:
    """Black or white, whichever stands out more (WCAG contrast) on ``fill`` drawn at ``alpha``
    over a white axes: a mark on a bar or box stays visible on COIL's black."""
    rgb = [alpha * c + (1.0 - alpha) for c in to_rgb(fill)]
    lin = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in rgb]
    luminance = 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]
    # contrast with white, 1.05 / (L + 0.05), beats contrast with black, (L + 0.05) / 0.05
    return "#ffffff" if (luminance + 0.05) ** 2 < 1.05 * 0.05 else "#000000"


def legend_below(fig: Any, handles: Sequence[Any], labels: Sequence[str], **kw: Any) -> None:
    """``fig``'s legend below its axes (constrained layout makes room), never over a curve, in
    as many columns as the figure's width holds (about 0.06 in a character, small font)."""
    if not labels:
        return
    longest = max(len(line) for t in labels for line in t.splitlines())
    ncols = max(1, min(len(labels), int(fig.get_figwidth() / (0.06 * longest + 0.6))))
    fig.legend(handles, labels, loc="outside lower center", ncols=ncols, fontsize="small", **kw)
