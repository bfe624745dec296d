"""A report section under construction, and the pictures that need rendering in it.

:class:`Section` collects one task's part of ``report.json`` and the files written for it
(:meth:`Section.figure` turns a figure that fails into a note); :func:`add_strip` and
:func:`add_video` render the design strip and the best design's video, sharing one
:class:`Media` so that after a GL (or policy loader) failure the rest are skipped with its note.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cosil.analysis import summary
from cosil.analysis.intervals import DEFAULT_REPS
from cosil.analysis.report_stage import disk_full
from cosil.analysis.results import DesignRecord, PolicyLoader, RunData, Task, default_policy_loader
from cosil.analysis.strip import plot_design_strip
from cosil.analysis.style import method_label
from cosil.analysis.variants import method_slug
from cosil.analysis.video import record_video
from cosil.envs.base import RenderingUnavailable

__all__ = ["Media", "Options", "Section", "add_strip", "add_video"]


@dataclasses.dataclass(frozen=True)
class Options:
    """What ``build_report`` was asked for."""

    include_bootstrap: bool
    strips: bool
    videos: bool
    max_strip_designs: int
    tile: tuple[int, int]
    video_steps: int | None
    video_size: tuple[int, int]
    bootstrap_reps: int = DEFAULT_REPS
    drop_episodes: int = summary.DROP_EPISODES
    stats_seed: int = 0
    paired_reference: str = summary.BASELINE


@dataclasses.dataclass
class Media:
    """Rendering state shared by the tasks: after one GL (or loader) failure the other renders
    are skipped with the same note, since they would fail for the same cause."""

    loader: PolicyLoader | None
    gl_error: str | None = None
    loader_error: str | None = None


@dataclasses.dataclass
class Section:
    """One task's part of report.json while it is built, and the files written for it."""

    out: Path
    slug: str
    data: dict[str, Any]
    files: list[Path] = dataclasses.field(default_factory=list)

    def note(self, title: str, text: str) -> None:
        self.data["items"].append({"kind": "note", "title": title, "text": text})

    def figure(
        self, kind: str, title: str, make: Callable[..., dict[str, Any]], *args: Any, **kwargs: Any
    ) -> None:
        """``make(*args, path, **kwargs)`` into ``<slug>-<kind>.png``, or a note why not.
        ``RenderingUnavailable`` propagates: the caller notes it once for all renders."""
        path = self.out / f"{self.slug}-{kind}.png"
        try:
            self.data["figures"][kind] = make(*args, path, **kwargs)
        except RenderingUnavailable:
            raise
        except Exception as exc:  # noqa: BLE001 - one figure's failure must not stop the rest
            if disk_full(exc):  # but a full disk stops them all: one clear error, no notes
                raise
            msg = f"{title}: not made ({type(exc).__name__}: {exc})"
            warnings.warn(msg, RuntimeWarning, stacklevel=3)
            self.note(title, msg)
            self.data["notes"].append(msg)
            return
        self.files.append(path)
        item = {"kind": "image", "file": path.name, "title": title}
        svg = path.with_suffix(".svg")
        if svg.is_file():  # the statistics figures are written as SVG too
            self.files.append(svg)
            item["svg"] = svg.name
        self.data["items"].append(item)


def add_strip(
    section: Section, task: Task, method: str, run: RunData, opts: Options, media: Media
) -> None:
    title = f"Designs evolved by {method_label(method)} (seed {run.seed})"
    if media.gl_error:
        section.note(title, media.gl_error)
        return
    try:
        section.figure(
            f"{method_slug(method)}-strip", title, plot_design_strip, task.robot, run,
            max_designs=opts.max_strip_designs, tile=opts.tile,
        )  # fmt: skip
    except RenderingUnavailable as exc:
        media.gl_error = f"rendering unavailable: {exc}"
        section.note(title, media.gl_error)


def add_video(
    section: Section,
    task: Task,
    method: str,
    run: RunData,
    best: DesignRecord,
    opts: Options,
    media: Media,
) -> None:
    """The best design's policy walking into ``<slug>-<method>-best.mp4``, or a note why not."""
    title = f"Best {method_label(method)} design ({best.design_id}, seed {run.seed}, score "
    title += f"{best.score:.1f}) walking"
    note = media.gl_error or media.loader_error
    if note is None:
        try:
            loader = media.loader or default_policy_loader()
        except ImportError as exc:
            media.loader_error = note = (
                f"video skipped: the policy loader cosil.runs.policy_io is not available ({exc})"
            )
    if note is None:
        try:
            policy = loader(run.path, best.design_id)
            path = _record_best(task, method, best, policy, opts, section.out)
        except RenderingUnavailable as exc:
            media.gl_error = note = f"rendering unavailable: {exc}"
        except Exception as exc:  # noqa: BLE001 - e.g. a missing checkpoint
            if disk_full(exc):  # no note: the report itself cannot be written either
                raise
            note = f"video not made ({type(exc).__name__}: {exc})"
        else:
            section.files.append(path)
            section.data["items"].append({"kind": "video", "file": path.name, "title": title})
            return
    section.note(title, note)


def _record_best(
    task: Task, method: str, best: DesignRecord, policy: Any, opts: Options, out: Path
) -> Path:
    """Record ``policy`` on ``best``'s design into ``<task>-<method>-best.mp4`` (or .gif); a
    stale clip of the other format goes when the report is moved into place (report_stage)."""
    target = out / f"{task.slug}-{method_slug(method)}-best.mp4"
    width, height = opts.video_size
    return record_video(
        task.robot, best.design, policy, target, steps=opts.video_steps, width=width, height=height
    )
