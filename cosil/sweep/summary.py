"""The summary of a sweep: one row per run (state, attempts, best score, designs, wall time),
written to ``DIR/summary.csv`` and ``DIR/summary.json`` and shown as a table, live while the
sweep runs."""

from __future__ import annotations

import contextlib
import csv
import io
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from cosil.runs.atomic import atomic_write_json, atomic_write_text
from cosil.sweep.manifest import Manifest, now
from cosil.sweep.plan import SweepRun
from cosil.sweep.rundirs import episodes_done, read_designs, run_status

__all__ = [
    "SUMMARY_FIELDS",
    "check_summary",
    "live_display",
    "live_table",
    "render_table",
    "summary_rows",
    "write_summary",
]

SUMMARY_FIELDS = (
    "run",
    "robot",
    "method",
    "seed",
    "state",
    "attempts",
    "failures",
    "best_score",
    "designs_done",
    "designs_total",
    "wall_time_s",
    "detail",
)


def summary_rows(
    runs: Sequence[SweepRun],
    manifest: Manifest,
    retries: int,
    live: dict[str, str] | None = None,
    blocked: dict[str, str] | None = None,
) -> list[dict[str, Any]]:
    """One row per run: state (completed, running, failed, interrupted, blocked, pending),
    attempts, best score, designs done and wall time summed over attempts."""
    rows = []
    for run in runs:
        attempts = manifest.attempts("run", run.name)
        failures = manifest.failures(run.name)
        designs = read_designs(run.path)
        scores = [d["score"] for d in designs if d.get("score") is not None]
        state, detail = _state(run, attempts, failures, retries, live or {}, blocked or {})
        walls = [a["wall_time"] for a in attempts if a.get("wall_time") is not None]
        rows.append(
            {
                "run": run.name,
                "robot": run.robot,
                "method": run.method,
                "seed": run.seed,
                "state": state,
                "attempts": len(attempts),
                "failures": failures,
                "best_score": max(scores) if scores else None,
                "designs_done": len(designs),
                "designs_total": run.total_designs,
                "wall_time_s": round(sum(walls), 1) if walls else None,
                "detail": detail,
            }
        )
    return rows


def _state(
    run: SweepRun,
    attempts: list[dict[str, Any]],
    failures: int,
    retries: int,
    live: dict[str, str],
    blocked: dict[str, str],
) -> tuple[str, str]:
    """A run's state and the detail shown with it."""
    status = run_status(run.path)
    if run.name in live:
        return "running", live[run.name]
    if status == "completed":
        return "completed", ""
    if run.name in blocked:
        return "blocked", blocked[run.name]
    if attempts and attempts[-1].get("outcome") == "failed":
        detail = attempts[-1].get("detail", "")
        if failures > retries:
            detail = f"gave up after {failures} failures; {detail}".rstrip("; ")
        return "failed", detail
    if attempts or status is not None:
        return "interrupted", ""
    return "pending", ""


def _fmt_time(s: float | None) -> str:
    from cosil.runs.progress import format_duration

    return format_duration(s)


def render_table(rows: Sequence[dict[str, Any]], title: str) -> Any:
    """The summary as a rich Table."""
    from rich.table import Table

    colours = {"completed": "green", "running": "cyan", "failed": "red", "blocked": "red"}
    table = Table(title=title, title_justify="left")
    for col, justify in (
        ("run", "left"),
        ("state", "left"),
        ("attempts", "right"),
        ("best score", "right"),
        ("designs", "right"),
        ("wall time", "right"),
        ("detail", "left"),
    ):
        table.add_column(col, justify=justify)  # type: ignore[arg-type]
    for r in rows:
        colour = colours.get(r["state"], "yellow")
        table.add_row(
            r["run"],
            f"[{colour}]{r['state']}[/{colour}]",
            str(r["attempts"]),
            "-" if r["best_score"] is None else f"{r['best_score']:.2f}",
            f"{r['designs_done']}/{r['designs_total']}",
            _fmt_time(r["wall_time_s"]),
            r["detail"],
        )
    return table


def check_summary(out: Path) -> None:
    """Refuse, before any work, a folder where the summary goes (it would fail at the end,
    once every run has trained); a link or another file there is replaced, never followed."""
    for name in ("summary.csv", "summary.json"):
        path = out / name
        if path.is_dir() and not path.is_symlink():
            raise ValueError(
                f"{path} is a directory; the sweep writes its summary table there (move the "
                "folder away, or choose another --out)"
            )


def write_summary(out: Path, rows: Sequence[dict[str, Any]]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=SUMMARY_FIELDS, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: "" if r[k] is None else r[k] for k in SUMMARY_FIELDS})
    atomic_write_text(out / "summary.csv", buf.getvalue())
    atomic_write_json(out / "summary.json", {"generated": now(), "runs": list(rows)})


def live_table(
    runs: Sequence[SweepRun],
    manifest: Manifest,
    retries: int,
    running: dict[str, str],
    blocked: dict[str, str],
    title: str,
) -> Any:
    """The table shown while the sweep runs: ``running`` (run name -> progress text) is
    updated to each running run's episode count."""
    for name in running:
        run = next(r for r in runs if r.name == name)
        running[name] = f"episode {episodes_done(run.path)}/{run.total_episodes}"
    rows = summary_rows(runs, manifest, retries, live=running, blocked=blocked)
    done = sum(r["state"] == "completed" for r in rows)
    return render_table(rows, f"{title}: {done}/{len(rows)} completed")


@contextlib.contextmanager
def live_display(
    console: Any, enabled: bool, table: Callable[[], Any]
) -> Iterator[Callable[[], None]]:
    """``table()`` on the terminal, redrawn by the refresh function this yields and gone at the
    end; not ``enabled`` (a log file): nothing is shown and refreshing does nothing."""
    if not enabled:
        yield lambda: None
        return
    from rich.live import Live

    with Live(table(), console=console, refresh_per_second=1, transient=True) as live:
        yield lambda: live.update(table())
