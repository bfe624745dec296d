"""``python -m cosil.cli``: the same as ``cosil``. Inside a folder you did not make, type
``cosil`` (or ``python -P -m cosil.cli``): ``python -m`` looks in the current folder first."""

from cosil.cli import console

console()
