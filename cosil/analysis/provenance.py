"""Where a report's numbers come from: each method's settings and what differs between
methods, the cosil version and commit that made each run (and the report), and each run's files.

* :func:`group_settings`: every ``config.json`` key of a task's runs (completed as each ran:
  ``CoDesignConfig.as_ran``), sorted into ``shared``
  (one value in every run), ``between`` (one value per method, not the same for all methods:
  what the comparison is about) and ``within`` (several values inside a method, e.g. the seed);
  the method and where the cache lives are left out.
  Values are compared as canonical JSON, so ``[256, 256]`` equals ``[256, 256]``.
* :func:`run_versions`: ``meta.json``'s ``cosil_version`` and git commit of the run's start and
  of each resume (a run resumed under another cosil is said so); unknown where it has none.
* :func:`run_links`: ``config.json`` and ``log.txt`` of a run, relative to the report folder,
  for the files that are there (a link is never followed to check).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from cosil.analysis.results import RunData, Task
from cosil.analysis.style import ordered_methods
from cosil.coadapt.config import CoDesignConfig
from cosil.runs.files import UnreadableFile, read_json
from cosil.runs.meta import collect_meta

__all__ = [
    "group_settings",
    "report_version",
    "run_links",
    "run_versions",
    "short_names",
    "version_summary",
]

#: config keys that say where a run kept its files, not how it ran, and the method itself
_LEFT_OUT = ("cache_dir", "method")
_LINKED = ("config.json", "log.txt")


def _canon(value: Any) -> str:
    return json.dumps(value, sort_keys=True)


def group_settings(task: Task) -> dict[str, Any]:
    """The task's settings by method (see the module docstring); values are JSON text."""
    methods = ordered_methods(list(task.runs_by_method))
    # As each run ran: a field an older cosil did not write counts as that cosil ran it.
    configs = {id(r): CoDesignConfig.as_ran(r.config) for rs in task.runs_by_method.values()
               for r in rs}  # fmt: skip
    keys = sorted({k for c in configs.values() for k in c})
    shared: dict[str, str] = {}
    between: dict[str, dict[str, str]] = {}
    within: dict[str, dict[str, list[str]]] = {}
    for key in keys:
        if key in _LEFT_OUT:
            continue
        per_method = {
            m: sorted({_canon(configs[id(r)].get(key)) for r in task.runs_by_method[m]})
            for m in methods
        }
        values = {v for vs in per_method.values() for v in vs}
        if len(values) == 1:
            shared[key] = values.pop()
        elif all(len(vs) == 1 for vs in per_method.values()):
            between[key] = {m: vs[0] for m, vs in per_method.items()}
        else:
            within[key] = per_method
    return {"methods": methods, "shared": shared, "between": between, "within": within}


def _read_meta(run: RunData) -> dict[str, Any]:
    path = run.path / "meta.json"
    try:
        meta = read_json(path) if os.path.lexists(path) else {}
    except (OSError, UnreadableFile):
        return {}
    return meta if isinstance(meta, dict) else {}


def _stamp(entry: Any) -> str:
    """``cosil VERSION (commit ABCDEF0[, dirty])`` of a meta.json entry."""
    entry = entry if isinstance(entry, dict) else {}
    version = entry.get("cosil_version")
    git = entry.get("git") if isinstance(entry.get("git"), dict) else {}
    commit = git.get("commit")
    text = f"cosil {version}" if isinstance(version, str) else "cosil version unknown"
    if isinstance(commit, str) and commit:
        text += f" (commit {commit[:10]}{', dirty' if git.get('dirty') else ''})"
    else:
        text += " (commit unknown)"
    return text


def run_versions(run: RunData) -> list[str]:
    """The distinct :func:`_stamp` of the run's start and resumes, in order."""
    meta = _read_meta(run)
    resumes = meta.get("resumes") if isinstance(meta.get("resumes"), list) else []
    stamps = [_stamp(meta) if meta else "cosil version unknown (no meta.json)"]
    stamps += [_stamp(r) for r in resumes]
    return list(dict.fromkeys(stamps))


def version_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[str]]:
    """The runs (``name`` of runs-table rows) each combination of versions made."""
    made: dict[str, list[str]] = {}
    for row in rows:
        made.setdefault(" then ".join(row["versions"]), []).append(row["name"])
    return made


def report_version() -> str:
    """The cosil that writes the report."""
    return _stamp(collect_meta())


def run_links(run: RunData, out: Path) -> dict[str, str]:
    """``{name: path relative to out}`` for the run's files of :data:`_LINKED` that exist."""
    links = {}
    for name in _LINKED:
        target = run.path / name
        if target.is_symlink() or not target.is_file():
            continue
        links[name] = Path(os.path.relpath(target.absolute(), out.absolute())).as_posix()
    return links


def short_names(paths: Sequence[Path]) -> dict[str, str]:
    """Each run path shortened to the part after the runs' common folder (the name alone
    for one run)."""
    if not paths:
        return {}
    absolute = [p.absolute() for p in paths]
    common = Path(os.path.commonpath(absolute)) if len(paths) > 1 else absolute[0].parent
    pairs = zip(paths, absolute, strict=True)
    return {str(p): a.relative_to(common).as_posix() or a.name for p, a in pairs}
