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
