"""What ``resume`` decides before it writes anything: the checkpoint to continue from (or a
refusal, naming each one rejected and why, or the rows no checkpoint covers), and whether
``config.json`` still matches it."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.loop import CoDesignRun, Hooks
from cosil.runs.atomic import RunDirError
from cosil.runs.files import TABLE_LIMIT, read_bytes
from cosil.runs.rundir import CHECKPOINTED, RunDir
from cosil.runs.session import Checkpoint, usable_checkpoint

__all__ = ["NoUsableCheckpoint", "check_config", "choose_checkpoint", "config_diff"]


class NoUsableCheckpoint(RunDirError):
    """Checkpoints exist but none can be continued from (resume refuses; see --restart)."""


def choose_checkpoint(
    run_dir: RunDir, config: CoDesignConfig, restart: bool
) -> tuple[Checkpoint | None, list]:
    """The checkpoint to continue from (None: start over) and those rejected on the way; a
    refusal if checkpoints are there but none is usable, or finished designs lack one. Reads
    only: it runs before the run directory is touched."""
    if restart:
        return None, []
    checkpoint, rejected = None, []
    if any(run_dir.checkpoints_dir.glob("ckpt-*.cosil")):
        # A run of the same shape to check each checkpoint against: P's size is no part of
        # that (its rows are verified chunk by chunk), so the template's P is a small one.
        template = CoDesignRun(
            config.replace(buffer_capacity=config.sac.batch_size), Hooks(log=lambda _m: None)
        )
        with warnings.catch_warnings():  # each one is named below, or logged once resumed
            warnings.filterwarnings("ignore", "skipping checkpoint", RuntimeWarning)
            checkpoint, rejected = usable_checkpoint(
                run_dir.path, config.schedule.buffer_capacity, template
            )
        del template
    lost = None if checkpoint is not None or rejected else _checkpoint_written(run_dir, config)
    if checkpoint is None and (rejected or lost):
        raise NoUsableCheckpoint(_refusal(run_dir, rejected, lost), run_dir.path)
    return checkpoint, rejected


def _checkpoint_written(run_dir: RunDir, config: CoDesignConfig) -> str | None:
    """Why the run must have written a checkpoint (then lost: deleted), or None for a run
    killed before its first one was whole (which starts over). A design's row is appended
    before the checkpoint at its end, and an adopted bootstrap's rows before the checkpoint
    that follows them: up to that many rows, a kill inside the first write leaves rows and no
    checkpoint; one row more, and that checkpoint was written."""
    s = config.schedule
    window = s.bootstrap_designs if config.bookkeeping.share_bootstrap else 0
    designs = _lines(run_dir.designs_path)
    if designs > max(window, 1):
        return f"although {designs} design{'s' * (designs != 1)} finished (each writes one)"
    # A kill inside that first write leaves exactly those designs' episodes: more (a design
    # under way) means a later checkpoint was written, whatever meta.json (older cosil) says.
    episodes = max(0, _lines(run_dir.metrics_path) - 1)
    if designs and episodes != designs * s.episodes_per_design:
        return (
            f"although {designs} design{'s' * (designs != 1)} finished and {episodes} episodes "
            "ran (a checkpoint follows each design)"
        )
    try:
        written = run_dir.meta.get(CHECKPOINTED) is True
    except (OSError, ValueError):
        return None  # no provenance to tell by; resume refuses an unreadable meta.json later
    return f"although {run_dir.meta_path} records one was written" if written else None


def _refusal(run_dir: RunDir, rejected: list, lost: str | None) -> str:
    if rejected:
        why = "; ".join(f"{p.name}: {reason}" for p, reason in rejected)
        reason = f"no usable checkpoint in {run_dir.checkpoints_dir} ({why})."
    else:
        rows = max(0, _lines(run_dir.metrics_path) - 1)
        reason = (
            f"{run_dir.metrics_path} has {rows} episode rows but no checkpoint covers them, "
            f"{lost}: were the checkpoints deleted?"
        )
    return f"{reason} Nothing was changed. `cosil resume {run_dir.path} --restart` starts it over"


def _lines(path: Path) -> int:
    """Complete lines of a run's table (read only, a regular file only; 0 if absent)."""
    try:
        return read_bytes(path, TABLE_LIMIT).count(b"\n")
    except FileNotFoundError:
        return 0


def config_diff(saved: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """``field: checkpoint X, config.json Y`` for every field whose values differ."""
    keys = sorted(set(saved) | set(current))
    return [
        f"{k}: checkpoint {saved.get(k, '(absent)')!r}, config.json {current.get(k, '(absent)')!r}"
        for k in keys
        if saved.get(k) != current.get(k)
    ]


def check_config(run_dir: RunDir, checkpoint: Checkpoint) -> None:
    current = json.loads(json.dumps(run_dir.config))
    saved = checkpoint.meta["config"]
    if not isinstance(saved, dict):
        raise ValueError(f"checkpoint {checkpoint.path.name} holds no config record")
    saved = dict(saved)
    for values in (saved, current):  # where the cache is changes no result (--cache-dir)
        values.pop("cache_dir", None)
    extensions = [e.get("designs") for e in run_dir.meta.get("extensions", [])]
    extended = bool(extensions) and current.get("designs") == extensions[-1]
    if extended and isinstance(saved.get("designs"), int) and saved["designs"] <= extensions[-1]:
        saved["designs"] = extensions[-1]  # extended on purpose: older checkpoints have fewer
    diff = config_diff(saved, current)
    if diff:
        raise ValueError(
            f"{run_dir.config_path} differs from the config of checkpoint {checkpoint.path.name}"
            f" ({'; '.join(diff)}); restore config.json, or start a new run with the new "
            f"settings (extending a run: cosil resume {run_dir.path} --designs N)"
        )
