"""What a test sees in a folder it gave cosil."""

from __future__ import annotations

from pathlib import Path


def made(folder: Path) -> list[str]:
    """The names in ``folder``, sorted, less the ``__pycache__`` Python itself writes beside an
    imported robot module when bytecode writing is on (as in CI)."""
    return sorted(p.name for p in folder.iterdir() if p.name != "__pycache__")
