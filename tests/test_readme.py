"""The README is a newcomer's first read, and what it and the pages it sends readers to show
runs as printed: its commands parse, its Python runs, the learning-core example too."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
DOCS = README.parent / "docs"
EXTENDING = DOCS / "extending.md"
COMMAND_PAGES = ("using", "robots", "sweeps", "reproducing")


def section(page: Path, heading: str) -> str:
    return page.read_text().split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]


def test_readme_is_a_first_read():
    text = README.read_text()
    first_screen = "\n".join(text.splitlines()[:30])
    assert len(text.splitlines()) <= 130
    assert "(docs/extending.md#adding-things)" in first_screen
    for page in ("using", "robots", "runs", "sweeps", "reproducing", "benchmarks", "extending"):
        assert f"(docs/{page}.md" in first_screen, page
    quick = section(README, "Quick start")
    assert all(f"make {target}" in quick for target in ("install", "demo", "test"))
    assert "python -P -m cosil" in text and "`cosil ...`" in text


def test_make_install_sets_up_and_runs_nothing():
    makefile = (README.parent / "Makefile").read_text()
    (rule,) = re.findall(r"^install: (.*)\n((?:\t.*\n)*)", makefile, flags=re.M)
    assert rule[0] == "$(STAMP)"  # the venv, and nothing after it but a note
    assert all(line.startswith("\t@echo ") for line in rule[1].splitlines()), rule[1]


def shell_commands(page: Path) -> list[list[str]]:
    """The ``cosil ...`` commands of a page's bash blocks (continuations joined, comments
    dropped; lines with ``...`` placeholders left out), as argument lists."""
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", page.read_text(), flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            words = shlex.split(line, comments=True)
            ops = [i for i, w in enumerate(words) if w in ("&", "&&", ";", "|", ">")]
            words = words[: ops[0]] if ops else words  # the command, not what the shell adds
            if words[:1] == ["cosil"] and "..." not in words:
                commands.append(words[1:])
    return commands


@pytest.mark.parametrize("page", [README, *(DOCS / f"{p}.md" for p in COMMAND_PAGES)])
def test_every_command_shown_parses(page: Path, capsys, monkeypatch):
    from cosil.cli import _import_robot_modules, build_parser

    monkeypatch.delenv("COSIL_ROBOT_MODULES", raising=False)  # restored afterwards
    commands = shell_commands(page)
    assert commands
    for argv in commands:
        _import_robot_modules(argv)
        try:
            build_parser().parse_args(argv)
        except SystemExit as exc:  # --help and --version exit 0; a bad command exits 2
            assert exc.code == 0, (argv, capsys.readouterr().err)


def test_readme_python_example_runs(tmp_path: Path):
    from test_export import fabricate

    run = fabricate(tmp_path / "walker", "walker")
    (code,) = re.findall(r"```python\n(.*?)```", section(README, "Using it"), flags=re.S)
    code = code.replace('"runs/walker-cosil-seed0"', repr(str(run)))
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    assert scope["action"].shape == (6,) and abs(scope["action"]).max() <= 1


def test_learning_core_example_runs(capsys):
    text = section(EXTENDING, "The learning core as a library")
    (code,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    exec(compile(code, "docs/extending.md", "exec"), {})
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
