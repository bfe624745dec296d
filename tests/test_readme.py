"""The README's learning-core example runs as printed."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_learning_core_example_runs(capsys):
    text = README.read_text()
    section = text.split("## The learning core as a library", 1)[1].split("\n## ", 1)[0]
    (code,) = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out
    assert "critic_loss_il" in printed and printed.strip().endswith("1")  # one demo replaced


def test_every_cross_reference_in_a_docstring_names_something_that_exists():
    """``:func:`cosil.x.y``` and the like: a renamed or moved name is caught here."""
    import importlib

    package = README.parent / "cosil"
    pattern = re.compile(r":(?:func|class|mod|meth|attr|data):`~?(cosil\.[\w.]+)`")
    missing = []
    for path in sorted(package.rglob("*.py")):
        for ref in pattern.findall(path.read_text()):
            parts = ref.split(".")
            for i in range(len(parts), 0, -1):  # the longest importable prefix, then attributes
                try:
                    obj = importlib.import_module(".".join(parts[:i]))
                except ImportError:
                    continue
                for name in parts[i:]:
                    obj = getattr(obj, name, missing)
                break
            if obj is missing:
                missing.append(f"{path.relative_to(package.parent)}: {ref}")
    assert not missing, missing
