"""``python -m cosil``: the same as ``cosil``."""

from cosil.cli import console

console()
