"""Every link in the README and docs/ pages leads somewhere: files exist, anchors name a heading
of their page, the code paths the pages name exist, and every page is reachable from the
README."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
ENV_ID = re.compile(r"cosil/\w+-v\d+")  # a Gymnasium id, not a path
CODE_PATH = re.compile(r"`((?:cosil|tests|benchmarks|examples|docs|lint)/[\w./-]*)`")


def prose(text: str) -> str:
    """``text`` without its fenced code blocks."""
    return re.sub(r"^```.*?^```", "", text, flags=re.M | re.S)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    return {slug(h) for h in re.findall(r"^#{1,6} (.+)$", prose(page.read_text()), flags=re.M)}


def links(page: Path) -> list[str]:
    return [
        t for t in LINK.findall(prose(page.read_text())) if not t.startswith(("http", "mailto:"))
    ]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_link_resolves(page: Path) -> None:
    broken = []
    for target in links(page):
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            broken.append(f"{target}: {file} does not exist")
        elif anchor and (file.suffix != ".md" or anchor not in anchors(file)):
            broken.append(f"{target}: no heading #{anchor} in {file.name}")
    assert not broken, broken


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_code_path_named_exists(page: Path) -> None:
    named = {p.rstrip(".,") for p in CODE_PATH.findall(page.read_text())}
    named = {p for p in named if "NAME" not in p and not ENV_ID.fullmatch(p)}
    missing = [p for p in sorted(named) if not (ROOT / p).exists()]
    assert not missing, missing


def test_every_page_is_reachable_from_the_readme() -> None:
    seen, todo = set(), [ROOT / "README.md"]
    while todo:
        page = todo.pop()
        if page in seen or page.suffix != ".md" or not page.is_file():
            continue
        seen.add(page)
        todo += [(page.parent / t.partition("#")[0]).resolve() for t in links(page) if t[0] != "#"]
    assert not [p.name for p in PAGES if p not in seen]


def test_the_checks_catch_a_broken_link(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text("# Title\n\n[ok](#title) [gone](other.md) [bad](#nowhere)\n```\n# no\n```\n")
    assert anchors(page) == {"title"}
    assert links(page) == ["#title", "other.md", "#nowhere"]
    assert slug("Algorithm 1, as implemented (`cosil/coadapt/loop.py`)") == (
        "algorithm-1-as-implemented-cosilcoadaptlooppy"
    )
