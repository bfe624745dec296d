"""A co-design run's lifecycle: run directory, logs, progress, checkpoints, exact resume.

``train(config, out)`` creates the run directory and runs; ``resume(out)`` continues from the
newest valid checkpoint. Checkpoints are written at every design boundary and every
``checkpoint_minutes`` at an episode boundary, and on SIGINT/SIGTERM before exiting. P is stored
in append-only chunks (``buffers/P``), so a checkpoint costs the same at hour 1 and hour 60.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.loop import CoDesignRun, DesignRecord, EpisodeRecord, Hooks
from cosil.coadapt.presets import bootstrap_config
from cosil.runs.cache import bootstrap_dir, cached_expert, expert_cache_path, locked
from cosil.runs.checkpoint import CheckpointManager
from cosil.runs.chunks import ChunkedArrayStore
from cosil.runs.metrics import DesignLog, EpisodeLog, TBWriter
from cosil.runs.policy_io import save_policy
from cosil.runs.progress import RunProgress
from cosil.runs.rundir import RunDir
from cosil.runs.runlog import FILE_ONLY, close_run_logger, setup_run_logger
from cosil.runs.signals import GracefulStop
from cosil.runs.state import restore_run, run_state


class Session:
    """Wires a :class:`CoDesignRun` to its run directory."""

    def __init__(self, run_dir: RunDir, config: CoDesignConfig, interactive: bool | None = None):
        self.run_dir = run_dir
        self.config = config
        self.interactive = interactive
        self.logger = setup_run_logger(run_dir.log_path)
        self.checkpoints = CheckpointManager(run_dir.path)
        self.p_store = ChunkedArrayStore(run_dir.buffers_dir / "P")
        self.episodes = EpisodeLog(run_dir.metrics_path)
        self.design_log = DesignLog(run_dir.designs_path)
        self.tb: TBWriter | None = None
        self.progress: RunProgress | None = None
        self.stop: GracefulStop | None = None
        self.last_checkpoint = time.monotonic()
        self.run = CoDesignRun(
            config,
            Hooks(
                episode=self._on_episode,
                design=self._on_design,
                log=self.logger.info,
                boundary=self._on_boundary,
                expert=lambda: cached_expert(config, self.logger.info),
            ),
        )

    # --------------------------------------------------------------------------- hooks
    def _on_episode(self, r: EpisodeRecord) -> None:
        self.episodes.append(asdict(r))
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

    def _on_design(self, r: DesignRecord, policy: Any) -> None:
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
            "design_rows": self.design_log.n_rows,
            "p_manifest": manifest,
        }
        self.checkpoints.save(run.progress.episode, state, meta=meta)
        self.last_checkpoint = time.monotonic()
        self.logger.info(f"checkpoint at episode {run.progress.episode}", extra={FILE_ONLY: True})

    def restore(self) -> bool:
        """Load the newest valid checkpoint; False when there is none (a fresh start)."""
        from cosil.runs.checkpoint import read_meta

        latest = self.checkpoints.load_latest()
        if latest is None:
            return False
        step, state = latest
        meta = read_meta(self.checkpoints.path_for(step))
        self.p_store = ChunkedArrayStore(self.run_dir.buffers_dir / "P", meta["p_manifest"])
        n = meta["p_manifest"]["n_rows"]
        keep = min(n, self.run.P.capacity)
        restore_run(self.run, state, self.p_store.load(n, start=n - keep))
        self.episodes.truncate_to(meta["metrics_rows"])
        self.design_log.truncate_to(meta["design_rows"])
        self.logger.info(f"resumed from the checkpoint at episode {step}")
        return True

    def adopt_bootstrap(self, path: Path) -> None:
        """Start from the shared bootstrap run at ``path`` (see cosil.runs.cache)."""
        import csv
        import json
        import shutil

        from cosil.runs.checkpoint import read_meta

        manager = CheckpointManager(path)
        step, state = manager.load_latest()
        meta = read_meta(manager.path_for(step))
        store = ChunkedArrayStore(path / "buffers" / "P", meta["p_manifest"])
        n = meta["p_manifest"]["n_rows"]
        keep = min(n, self.run.P.capacity)
        restore_run(self.run, state, store.load(n, start=n - keep), bootstrap=True)
        with open(path / "metrics.csv", newline="") as f:
            for row in list(csv.DictReader(f))[: meta["metrics_rows"]]:
                self.episodes.append(row)
        lines = (path / "designs.jsonl").read_text().splitlines()[: meta["design_rows"]]
        for line in lines:
            record = json.loads(line)
            fields = ("design_id", "design", "score", "episodes", "optimiser")
            values = [record.pop(k) for k in fields]
            self.design_log.append(*values, **record)
        (self.run_dir.path / "policies").mkdir(exist_ok=True)
        for policy in sorted((path / "policies").glob("design-*.cosil")):
            shutil.copyfile(policy, self.run_dir.path / "policies" / policy.name)
        self.logger.info(f"bootstrap designs from the shared run {path}")
        self.save_checkpoint()

    # ------------------------------------------------------------------------------ run
    def execute(self) -> list[DesignRecord]:
        run, c = self.run, self.config
        total = run.total_designs * c.schedule.episodes_per_design
        self.tb = TBWriter(self.run_dir.tb_dir, purge_step=run.progress.episode)
        self.run_dir.set_status("running")
        try:
            with (
                GracefulStop() as self.stop,
                RunProgress(
                    total, interactive=self.interactive, completed=run.progress.episode
                ) as self.progress,
            ):
                designs = run.run()
        except BaseException as exc:
            self.run_dir.set_status("failed", f"{type(exc).__name__}: {exc}")
            raise
        finally:
            self.tb.close()
            self.episodes.close()
        if run.progress.done:
            self.run_dir.set_status("completed")
            best = max(designs, key=lambda d: d.score)
            self.logger.info(
                f"done: {len(designs)} designs; best {best.design_id} score {best.score:.1f}; "
                f"results in {self.run_dir.path}"
            )
        else:
            self.run_dir.set_status("running", "stopped; continue with cosil resume")
        close_run_logger(self.logger)
        return designs


def _start(run_dir: RunDir, config: CoDesignConfig, interactive: bool | None) -> Session:
    """Continue from the newest checkpoint, else from the shared bootstrap, else afresh."""
    resumable = bool(CheckpointManager(run_dir.path).list_valid())
    # Before this run's logger exists: the bootstrap is a run (and a logger) of its own.
    bootstrap = None if resumable else prepare_bootstrap(config)
    session = Session(run_dir, config, interactive)
    if not (resumable and session.restore()):
        # A fresh start: drop rows an attempt killed before its first checkpoint left behind.
        session.episodes.truncate_to(0)
        session.design_log.truncate_to(0)
        if bootstrap is not None:
            session.adopt_bootstrap(bootstrap)
    return session


def train(config: CoDesignConfig, out: str | Path, interactive: bool | None = None) -> Session:
    """Start a new run in ``out`` (which must not hold a run) and run it."""
    run_dir = RunDir.create(out, config.to_dict())
    session = _start(run_dir, config, interactive)
    session.execute()
    return session


def resume(out: str | Path, interactive: bool | None = None) -> Session | None:
    """Continue the run in ``out`` from its newest valid checkpoint; None if it is complete."""
    run_dir = RunDir.open(out)
    if run_dir.status == "completed":
        logging.getLogger("cosil").info(f"{out}: the run is already complete")
        return None
    config = CoDesignConfig.from_dict(dict(run_dir.config))
    session = _start(run_dir, config, interactive)
    run_dir.record_resume(from_step=session.run.progress.episode)
    session.execute()
    return session


def load_state(out: str | Path) -> dict[str, np.ndarray]:
    """The newest checkpoint's state tree of a run (for analysis and tests)."""
    latest = CheckpointManager(Path(out)).load_latest()
    if latest is None:
        raise ValueError(f"{out} has no valid checkpoint")
    return latest[1]


def prepare_bootstrap(config: CoDesignConfig) -> Path | None:
    """The finished shared bootstrap run of ``config`` (computed or continued if needed)."""
    if config.schedule.bootstrap_designs == 0 or not config.bookkeeping.share_bootstrap:
        return None
    path = bootstrap_dir(config)
    with locked(path):
        if not path.exists():
            train(bootstrap_config(config), path, interactive=False)
        elif RunDir.open(path).status != "completed":
            resume(path, interactive=False)
    return path


def prepare_shared(config: CoDesignConfig, log: Callable[[str], None] = print) -> list[str]:
    """Compute (or find in the cache) the expert demonstrations and the bootstrap designs of
    ``config``, which other runs with the same robot, seed and settings reuse. Returns the
    cache paths."""
    paths = []
    if config.uses_imitation:
        path = expert_cache_path(config)
        with locked(path):
            cached_expert(config, log)
        paths.append(str(path))
    boot = prepare_bootstrap(config)
    if boot is not None:
        paths.append(str(boot))
    return paths
