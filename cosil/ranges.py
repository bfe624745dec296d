"""The allowed range of a numeric config field, declared once, in the field's metadata.

``lr: float = field(default=3e-4, metadata={"help": "...", "range": POSITIVE})``: the component
checks itself with :func:`check_fields` in its ``__post_init__`` (errors name
``SACConfig.lr``), and the co-design config checks the same declaration by the field's flat
name, which is also its flag and its ``config.json`` key (errors name ``lr``). A numeric leaf of
the co-design config without a ``range`` is refused when the config's fields are listed
(:func:`cosil.coadapt.fields.leaves`), so no field goes unchecked.

This module is the bottom layer: every component package may import it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import typing
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Range:
    """``low <= value <= high`` (``<`` where open); ``None`` bounds are unbounded. Every value
    is a finite number (an integer where the field is an ``int``)."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    none: str | None = None  #: what None means, where None is allowed
    items: bool = False  #: a non-empty sequence whose items are each in the range
    length: int | None = None  #: with ``items``: exactly this many
    text: str | None = None  #: what the error says is allowed, instead of the bounds

    def describe(self) -> str:
        """What is allowed, as the error says it (``it must be in (0, 1]``)."""
        if self.text is not None:
            return self.text
        if self.low is not None and self.high is not None:
            lo, hi = "(" if self.low_open else "[", ")" if self.high_open else "]"
            bounds = f"in {lo}{_num(self.low)}, {_num(self.high)}{hi}"
        elif self.low is not None:
            bounds = f"{'>' if self.low_open else '>='} {_num(self.low)}"
        elif self.high is not None:
            bounds = f"{'<' if self.high_open else '<='} {_num(self.high)}"
        else:
            bounds = "a finite number"
        return f"it must be {bounds}" + (f" (none: {self.none})" if self.none else "")

    def why_not(self, value: Any, integer: bool = False) -> str | None:
        """Why ``value`` is out of the range (None: it is in)."""
        if value is None:
            return None if self.none is not None else self.describe()
        if not self.items:
            return None if self._ok(value, integer) else self.describe()
        if not isinstance(value, tuple | list) or not value:
            return self.describe()
        if self.length is not None and len(value) != self.length:
            return self.describe()
        return None if all(self._ok(v, integer) for v in value) else self.describe()

    def _ok(self, x: Any, integer: bool) -> bool:
        number = numbers.Integral if integer else numbers.Real
        if isinstance(x, bool) or not isinstance(x, number) or not math.isfinite(x):
            return False
        if self.low is not None and not (x > self.low if self.low_open else x >= self.low):
            return False
        return self.high is None or (x < self.high if self.high_open else x <= self.high)


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else str(x)


AT_LEAST_0 = Range(low=0)
AT_LEAST_1 = Range(low=1)
POSITIVE = Range(low=0, low_open=True)
UNIT = Range(low=0, high=1)  #: [0, 1]
UNIT_OPEN_LOW = Range(low=0, high=1, low_open=True)  #: (0, 1]
FINITE = Range()
LAYERS = Range(low=1, items=True, text="it must be one or more layer sizes, each >= 1")


def integer_fields(cls: type) -> frozenset[str]:
    """The fields of dataclass ``cls`` whose values are integers (``int``, ``int | None``,
    ``tuple[int, ...]``)."""
    return _integer_fields(cls)


@functools.cache
def _integer_fields(cls: type) -> frozenset[str]:
    hints = typing.get_type_hints(cls)
    return frozenset(name for name, kind in hints.items() if int in _atoms(kind))


def _atoms(kind: Any) -> set[Any]:
    args = typing.get_args(kind)
    return {kind} if not args else set().union(*(_atoms(a) for a in args))


def check_fields(config: Any) -> None:
    """Raise ``ValueError`` for the first field of dataclass ``config`` that is outside its
    declared ``range``, naming the class, the field, the value and what is allowed."""
    integers = integer_fields(type(config))
    for f in dataclasses.fields(config):
        declared = f.metadata.get("range")
        if declared is None:
            continue
        value = getattr(config, f.name)
        reason = declared.why_not(value, integer=f.name in integers)
        if reason is not None:
            name = f"{type(config).__name__}.{f.name}"
            raise ValueError(f"{name} = {value!r} is not allowed; {reason}")
