"""A co-design run wired to its run directory: logs, progress, checkpoints, exact restore.

Checkpoints are written at every design boundary, every ``checkpoint_minutes`` at an episode
boundary, and on SIGINT/SIGTERM before exiting. P is stored in append-only chunks
(``buffers/P``), so a checkpoint costs the same at hour 1 and hour 60. Each checkpoint records
the config it was made with. Starting, resuming and sharing runs: :mod:`cosil.runs.lifecycle`.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.diagnostics import DIAGNOSTIC_FIELDS
from cosil.coadapt.loop import CoDesignRun, DesignRecord, EpisodeRecord, Hooks
from cosil.envs import cosil_command
from cosil.runs.atomic import RunDirError
from cosil.runs.cache import bootstrap_dir, cached_expert
from cosil.runs.checkpoint import CheckpointError
from cosil.runs.checkpoints import CheckpointManager
from cosil.runs.chunks import ChunkedArrayStore
from cosil.runs.files import TABLE_LIMIT, loads_json, read_text
from cosil.runs.metrics import DesignLog, EpisodeLog, TBWriter
from cosil.runs.policy_io import save_policy
from cosil.runs.progress import RunProgress
from cosil.runs.rundir import RunDir
from cosil.runs.runlog import FILE_ONLY, close_run_logger, setup_run_logger
from cosil.runs.signals import GracefulStop, graceful_stop
from cosil.runs.state import restore_run, run_state
from cosil.runs.statecheck import check_counts, check_state


@dataclass
class Checkpoint:
    """A checkpoint chosen to continue from, with every buffer chunk it needs verified."""

    path: Path
    step: int
    state: dict[str, Any]
    meta: dict[str, Any]


def usable_checkpoint(
    run_path: Path, p_capacity: int, run: CoDesignRun | None = None, agent: Any = None
) -> tuple[Checkpoint | None, list]:
    """The newest checkpoint of ``run_path`` that verifies, holds a run state (one ``run`` can
    be restored from, if given, with ``agent``'s networks if given; see :func:`check_state`)
    and whose P chunks (the last ``p_capacity`` rows, what a restore reads) are intact; and
    ``(path, why)`` of each one rejected on the way."""
    manager = CheckpointManager(run_path, read_only=True)
    accepted: dict[str, Any] = {}

    def chunks_intact(step: int, tree: Any, meta: dict[str, Any]) -> None:
        try:
            check_state(tree, run, agent)
        except ValueError as exc:
            raise CheckpointError(f"{manager.path_for(step)}: {exc}") from None
        needed = ("p_manifest", "metrics_rows", "design_rows", "config")
        missing = [k for k in needed if not isinstance(meta, dict) or k not in meta]
        if missing:
            raise CheckpointError(f"its record lacks {missing}")
        try:
            check_counts(meta, ("metrics_rows", "design_rows", "diagnostics_rows", "episode"))
        except ValueError as exc:
            raise CheckpointError(f"{manager.path_for(step)}: {exc}") from None
        p_dir = run_path / "buffers" / "P"
        if not os.path.lexists(p_dir):  # deleted: nothing to restore P from (never re-made)
            raise CheckpointError(f"{manager.path_for(step)}: {p_dir} is missing")
        try:
            store = ChunkedArrayStore(p_dir, meta["p_manifest"], create=False)
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"its buffer manifest is damaged ({exc!r})") from None
        counted = (tree["p_rows"], tree["progress"]["episode"])
        if counted != (store.n_rows, meta.get("episode", counted[1])):
            raise CheckpointError(
                f"{manager.path_for(step)}: its state counts {counted[0]} rows of P and "
                f"{counted[1]} episodes; its record {store.n_rows} and {meta.get('episode')}"
            )
        store.verify(start=max(0, store.n_rows - p_capacity))
        accepted["meta"] = meta

    latest = manager.load_latest(accept=chunks_intact)
    if latest is None:
        return None, manager.rejected
    step, state = latest
    return Checkpoint(manager.path_for(step), step, state, accepted["meta"]), manager.rejected


class Session:
    """Wires a :class:`CoDesignRun` to its run directory."""

    def __init__(self, run_dir: RunDir, config: CoDesignConfig, interactive: bool | None = None):
        run_dir.check()  # what follows opens files by path under it
        self.run_dir = run_dir
        self.config = config
        self.interactive = interactive
        self.logger = setup_run_logger(run_dir.log_path)
        self.checkpoints = CheckpointManager(run_dir.path)
        self.p_store = ChunkedArrayStore(run_dir.buffers_dir / "P")
        self.episodes = EpisodeLog(run_dir.metrics_path)
        self.diagnostics = EpisodeLog(run_dir.diagnostics_path, DIAGNOSTIC_FIELDS)
        self.design_log = DesignLog(run_dir.designs_path)
        self.tb: TBWriter | None = None
        self.progress: RunProgress | None = None
        self.stop: GracefulStop | None = None
        self.last_checkpoint = time.monotonic()
        self.checkpointed = False  # meta.json marked (see RunDir.mark_checkpointed) by this one
        self.run = CoDesignRun(
            config,
            Hooks(
                episode=self._on_episode,
                design=self._on_design,
                log=self.logger.info,
                boundary=self._on_boundary,
                expert=self._expert,
            ),
        )

    def _expert(self) -> tuple[Any, dict]:
        """D^E from the cache (or trained), its description kept beside the run's logs."""
        demos, info = cached_expert(self.config, self.logger.info)
        self.run_dir.write_json(self.run_dir.expert_path, info)
        returns = info.get("training_returns") or [float("nan")]
        self.logger.info(
            f"expert: demonstrations mean return {np.mean(info['demo_returns']):.1f} "
            f"(min {np.min(info['demo_returns']):.1f}); last training return {returns[-1]:.1f}"
        )
        return demos, info

    # --------------------------------------------------------------------------- hooks
    def _on_episode(self, r: EpisodeRecord) -> None:
        self.run_dir.check()  # the run directory swapped for a link mid-run: stop here
        row = asdict(r)
        diagnostics = row.pop("diagnostics")
        self.episodes.append(row)
        self.diagnostics.append(
            {f: diagnostics.get(f) for f in DIAGNOSTIC_FIELDS}
            | {"design_id": r.design_id, "episode": r.episode}
        )
        il = "" if r.il_return is None else f" imitation {r.il_return:.2f}"
        msg = (
            f"design {r.design_id} episode {r.episode}: return {r.env_return:.2f}{il} "
            f"({r.episode_length} steps{', unstable' if r.unstable else ''})"
        )
        if self.progress is not None:
            self.progress.update(design=r.design_id, episode=r.episode, ret=r.env_return)
            self.progress.log_episode(self.logger, msg)
        if self.tb is not None:
            self.tb.scalars({"episode/env_return": r.env_return}, r.episode)
            self.tb.scalars({"episode/length": r.episode_length}, r.episode)
            if r.il_return is not None:
                self.tb.scalars({"episode/il_return": r.il_return}, r.episode)
            self.tb.scalars(
                {f"diagnostics/{k}": v for k, v in diagnostics.items() if v is not None},
                r.episode,
            )

    def _on_design(self, r: DesignRecord, policy: Any) -> None:
        self.run_dir.check()
        hidden = self.config.sac.hidden_sizes
        act_dim = self.run.learner.act_dim
        save_policy(self.run_dir.path, r.design_id, policy, hidden, r.design, act_dim=act_dim)
        self.design_log.append(
            r.design_id,
            r.design,
            r.score,
            r.episodes,
            r.optimiser,
            phase=r.phase,
            wall_time=r.wall_time,
            surrogate=r.surrogate,
        )
        if self.tb is not None:
            self.tb.scalars({"design/score": r.score}, r.design_id)

    def _on_boundary(self, run: CoDesignRun, design_end: bool) -> bool:
        stop = self.stop is not None and self.stop.stop_requested
        due = (
            time.monotonic() - self.last_checkpoint
            >= 60 * self.config.bookkeeping.checkpoint_minutes
        )
        if design_end or due or stop or run.progress.done:
            self.save_checkpoint()
        if stop:
            self.logger.info(f"stopping on {self.stop.signal_name}: checkpoint written")
        return stop

    # ----------------------------------------------------------------------- checkpoints
    def save_checkpoint(self) -> None:
        run = self.run
        manifest = self.p_store.sync(run.P.arrays, run.p_rows)
        state = run_state(run)
        meta = {
            "episode": run.progress.episode,
            "design_id": run.progress.design_id,
            "metrics_rows": self.episodes.n_rows,
            "diagnostics_rows": self.diagnostics.n_rows,
            "design_rows": self.design_log.n_rows,
            "p_manifest": manifest,
            "config": json.loads(json.dumps(self.config.to_dict())),
        }
        self.checkpoints.save(run.progress.episode, state, meta=meta)
        if not self.checkpointed:
            self.run_dir.mark_checkpointed()  # so lost checkpoints are never taken for none
            self.checkpointed = True
        self.last_checkpoint = time.monotonic()
        self.logger.info(f"checkpoint at episode {run.progress.episode}", extra={FILE_ONLY: True})

    def restore(self, checkpoint: Checkpoint) -> None:
        """Continue from ``checkpoint`` (see :func:`usable_checkpoint`)."""
        for log, key in ((self.episodes, "metrics_rows"), (self.design_log, "design_rows")):
            if log.n_rows < checkpoint.meta[key]:
                raise RunDirError(
                    f"{log.path} has {log.n_rows} rows but checkpoint {checkpoint.path.name} "
                    f"counts {checkpoint.meta[key]}: rows the run wrote were deleted; restore "
                    f"the file, or start over with cosil resume {self.run_dir.path} --restart",
                    log.path,
                )
        self.episodes.check_rows(checkpoint.meta["metrics_rows"])
        manifest = checkpoint.meta["p_manifest"]
        self.p_store = ChunkedArrayStore(self.run_dir.buffers_dir / "P", manifest)
        n = manifest["n_rows"]
        keep = min(n, self.run.P.capacity)
        restore_run(self.run, checkpoint.state, self.p_store.load(n, start=n - keep))
        self.episodes.truncate_to(checkpoint.meta["metrics_rows"])
        # checkpoints from before diagnostics existed count the same rows as metrics.csv
        rows = checkpoint.meta.get("diagnostics_rows", checkpoint.meta["metrics_rows"])
        self.diagnostics.truncate_to(min(rows, self.diagnostics.n_rows))
        self.design_log.truncate_to(checkpoint.meta["design_rows"])
        self.logger.info(f"resumed from the checkpoint at episode {checkpoint.step}")

    def adopt_bootstrap(self, path: Path, checkpoint: Checkpoint) -> None:
        """Start from the shared bootstrap run at ``path`` (verified by the caller)."""
        meta, manifest = checkpoint.meta, checkpoint.meta["p_manifest"]
        store = ChunkedArrayStore(path / "buffers" / "P", manifest)
        n = manifest["n_rows"]
        keep = min(n, self.run.P.capacity)
        restore_run(self.run, checkpoint.state, store.load(n, start=n - keep), bootstrap=True)
        self.run_dir.check()
        # This run's P store starts as the bootstrap's (all its rows, even those P's ring no
        # longer holds): its chunk files, copied.
        own = self.run_dir.buffers_dir / "P"
        for chunk in manifest["chunks"]:
            _copy_plain(path / "buffers" / "P" / chunk["file"], own / chunk["file"])
        self.p_store = ChunkedArrayStore(own, manifest)
        for row in _table(path / "metrics.csv")[: meta["metrics_rows"]]:
            self.episodes.append(row)
        if (path / "diagnostics.csv").is_file():
            for row in _table(path / "diagnostics.csv")[: meta.get("diagnostics_rows", 0)]:
                self.diagnostics.append({k: row.get(k) or None for k in DIAGNOSTIC_FIELDS})
        lines = read_text(path / "designs.jsonl", TABLE_LIMIT).splitlines()[: meta["design_rows"]]
        for n, line in enumerate(lines, 1):
            record = loads_json(line, f"{path / 'designs.jsonl'} line {n}")
            fields = ("design_id", "design", "score", "episodes", "optimiser")
            values = [record.pop(k) for k in fields]
            self.design_log.append(*values, **record)
        (self.run_dir.path / "policies").mkdir(exist_ok=True)
        for policy in sorted((path / "policies").glob("design-*.cosil")):
            _copy_plain(policy, self.run_dir.path / "policies" / policy.name)
        self.logger.info(f"bootstrap designs from the shared run {path}")
        self.save_checkpoint()

    # ------------------------------------------------------------------------------ run
    def _heading(self) -> str:
        """What runs where: a shared bootstrap (a run of its own in the cache) says so."""
        c, run = self.config, self.run
        n = run.total_designs
        what = f"{c.robot} {c.method} seed {c.seed}, {n} design{'s' * (n != 1)}"
        shared = self.run_dir.path.resolve() == bootstrap_dir(c).resolve()
        kind = "the shared bootstrap (every method of this seed adopts it)" if shared else "run"
        return f"{kind} in {self.run_dir.path}: {what}, from episode {run.progress.episode}"

    def _stops_early(self) -> bool:
        """Whether a signal came while the run was prepared (see graceful_stop): it then stops
        before its first step, on the checkpoint it has (none: resume starts it over)."""
        if not self.stop.stop_requested or self.run.progress.done:
            return False
        self.logger.info(f"stopping on {self.stop.signal_name} before the run went on")
        return True

    def execute(self) -> list[DesignRecord]:
        run, c = self.run, self.config
        total = run.total_designs * c.schedule.episodes_per_design
        self.run_dir.check()
        aborted = False
        try:  # a second Ctrl-C from here on marks the run stopped (train holds the handlers)
            self.tb = TBWriter(self.run_dir.tb_dir, purge_step=run.progress.episode)
            self.run_dir.set_status("running")
            self.logger.info(self._heading())
            with (
                graceful_stop() as self.stop,
                RunProgress(
                    total, interactive=self.interactive, completed=run.progress.episode
                ) as self.progress,
            ):
                designs = run.designs if self._stops_early() else run.run()
        except KeyboardInterrupt:  # a second Ctrl-C: no checkpoint now, the last one stands
            aborted = True
            self.logger.warning(
                "aborted by a second SIGINT; resume continues from the last checkpoint, if any"
            )
            self.run_dir.set_status("stopped", f"aborted; {resume_hint(c.robot)}")
            raise
        except BaseException as exc:
            self.run_dir.set_status("failed", f"{type(exc).__name__}: {exc}")
            raise
        finally:
            if self.tb is not None and aborted:
                self.tb.abandon()
            elif self.tb is not None:
                self.tb.close()
            self.episodes.close()
            self.diagnostics.close()
        if run.progress.done:
            self.run_dir.set_status("completed")
            best = max(designs, key=lambda d: d.score)
            self.logger.info(
                f"done: {len(designs)} design{'s' * (len(designs) != 1)}; "
                f"best: design {best.design_id} (score {best.score:.1f}); "
                f"results in {self.run_dir.path}"
            )
        else:
            self.run_dir.set_status("stopped", resume_hint(c.robot))
        close_run_logger(self.logger)
        return designs


def resume_hint(robot: str) -> str:
    """The status line's hint for a stopped run of ``robot`` (its modules, if the user's)."""
    return f"continue with {cosil_command(robot)} resume"


def _table(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(read_text(path, TABLE_LIMIT).splitlines()))


def _copy_plain(src: Path, dst: Path) -> None:
    """Copy a file of a shared cache entry, refusing a link (it could point anywhere)."""
    if src.is_symlink() or not src.is_file():
        raise RunDirError(f"{src} is not a plain file; the shared cache entry is unusable", src)
    shutil.copyfile(src, dst)
