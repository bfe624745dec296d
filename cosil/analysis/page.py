"""``index.html``: the report's data rendered through ``templates/report.html`` (Jinja2).

Autoescape is on, so every value (run paths, config values, notes) is HTML-escaped; the
template holds all markup.
"""

from __future__ import annotations

import functools
import shlex
from collections.abc import Mapping, Sequence
from typing import Any

import jinja2

from cosil.analysis.results import Task
from cosil.analysis.style import method_label
from cosil.analysis.variants import method_slug
from cosil.envs import cosil_command

__all__ = ["fmt_interval", "fmt_number", "fmt_seconds", "render_page"]

NONE = "\u2014"  #: an em dash: no value here (not applicable, or not logged)


def fmt_seconds(s: float | None) -> str:
    """``H:MM:SS``, or a dash when there is none."""
    if s is None:
        return NONE
    s = int(round(s))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def fmt_number(v: float | None, fmt: str = ".1f") -> str:
    """``v`` formatted, or a dash where there is no value (not applicable or not logged)."""
    return NONE if v is None else format(v, fmt)


def fmt_interval(est: Mapping[str, Any] | None, fmt: str = ".1f") -> str:
    """An :mod:`~cosil.analysis.intervals` estimate as ``value [low, high]``; the interval
    is "n/a" with fewer than two runs, the whole estimate "n/a" without any."""
    if not est or est.get("value") is None:
        return "n/a"
    value = format(est["value"], fmt)
    if est.get("low") is None or est.get("high") is None:
        return f"{value} [n/a]"
    return f"{value} [{format(est['low'], fmt)}, {format(est['high'], fmt)}]"


@functools.cache
def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("cosil.analysis", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,  # a misspelt field fails loudly, not as blank
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters.update(
        seconds=fmt_seconds,
        number=fmt_number,
        interval=fmt_interval,
        method_label=method_label,
        method_slug=method_slug,
        shell=lambda v: shlex.quote(str(v)),  # a command a reader pastes: quoted as the shell needs
    )
    return env


def render_page(data: Mapping[str, Any], tasks: Sequence[Task]) -> str:
    """The page for ``data`` (report.json's content), one section per task in ``tasks``."""
    # ``cosil`` as the task's commands spell it (a robot of the user's own: with its modules);
    # this process's, not report.json's: another machine has its modules elsewhere.
    sections = [
        {"slug": t.slug, "label": t.label, "cosil_command": cosil_command(t.robot)}
        | data["tasks"][t.label]
        for t in tasks
    ]
    template = _environment().get_template("report.html")
    return template.render(
        generated=data["generated"],
        cosil=data["cosil"],
        n_runs=len(data["runs"]),
        tasks=sections,
        include_bootstrap=data["include_bootstrap"],
        fractions=", ".join(f"{100 * f:g}%" for f in data["score_top_fractions"]),
    )
