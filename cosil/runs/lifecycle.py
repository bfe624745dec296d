"""Starting, continuing and sharing runs: ``train``, ``resume`` and the shared bootstrap.

A run directory is evidence; nothing in it is rewritten behind the user's back:

* one writer at a time (the run directory's lock, held for the whole run);
* ``resume`` continues from the newest checkpoint whose file *and* buffer chunks verify,
  falling back to the older one; with none usable it refuses, changing nothing (the reason is
  the error), unless ``restart`` is asked for;
* ``resume`` refuses a ``config.json`` that differs from the checkpoint's config, listing the
  fields; the one deliberate change is ``designs=N`` (extend the run), recorded in meta.json
  (``--cache-dir`` changes no result and is only recorded there);
* cached shared parts (expert, bootstrap) are checked against what their key stands for.
"""

from __future__ import annotations

import errno
import logging
import os
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np

from cosil.coadapt.config import BEFORE_FIELD, CoDesignConfig
from cosil.coadapt.learner import learner_for
from cosil.coadapt.presets import bootstrap_config
from cosil.runs.atomic import RunDirError
from cosil.runs.bootstrap_entry import BadEntry, check_adoptable
from cosil.runs.cache import (
    bootstrap_dir,
    cached_expert,
    key_values,
    locked,
    set_aside,
)
from cosil.runs.checkpoints import CheckpointManager
from cosil.runs.choose import NoUsableCheckpoint, check_config, choose_checkpoint
from cosil.runs.files import UnreadableFile
from cosil.runs.preflight import (
    check_cache_flag,
    check_memory,
    ensure_cache,
    make_cache_flag,
    preflight,
)
from cosil.runs.rundir import RunDir
from cosil.runs.runlog import close_run_logger, setup_run_logger
from cosil.runs.session import Checkpoint, Session, resume_hint, usable_checkpoint
from cosil.runs.signals import graceful_stop


def train(
    config: CoDesignConfig,
    out: str | Path,
    interactive: bool | None = None,
    *,
    cache_origin: Path | None = None,
) -> Session:
    """Start a new run in ``out`` (which must not hold a run) and run it; ``cache_origin``:
    the config file ``cache_dir`` came from, if not the command line (see ensure_cache)."""
    RunDir.check_new(out)  # before the cache is created for it
    given = config.bookkeeping.cache_dir
    if given and not os.path.isabs(given):  # recorded absolute: a resume from elsewhere finds it
        config = config.replace(cache_dir=os.path.abspath(given))
    preflight(config, cache_origin)
    # The handlers before the directory says running: a signal while the run prepares (the
    # shared bootstrap, its adoption) stops it as one in its loop does (see graceful_stop).
    with graceful_stop():
        run_dir = RunDir.create(out, config.to_dict())
        try:
            try:
                bootstrap = prepare_bootstrap(config)
                session = Session(run_dir, config, interactive)
                if bootstrap is not None:
                    session.adopt_bootstrap(*bootstrap)
            except (StoppedBySignal, KeyboardInterrupt) as exc:  # a Ctrl-C outside a session
                _mark_stopped(run_dir, exc, config.robot)
                raise
            except BaseException as exc:  # execute() marks its own failures
                run_dir.set_status("failed", f"{type(exc).__name__}: {exc}")
                raise
            session.execute()
            return session
        except RunDirError as exc:
            raise _disk_full_hint(run_dir, exc) from None
        finally:
            close_run_logger()  # also when it failed before execute() closed it
            run_dir.release()


def resume(
    out: str | Path,
    interactive: bool | None = None,
    *,
    restart: bool = False,
    designs: int | None = None,
    cache_dir: str | Path | None = None,
) -> Session | None:
    """Continue the run in ``out`` from its newest usable checkpoint; None if it is complete.

    ``restart``: start the run over from episode 0 (asked for: e.g. no checkpoint is usable,
    which is otherwise refused).
    ``designs``: extend the run to that many optimised designs (never fewer than it has).
    ``cache_dir``: the cache to use instead of the run's ``cache_dir`` (config.json keeps its
    own); it holds only shared parts checked against their keys, so no result changes.

    Everything that can refuse is decided before the run is touched: a refusal leaves the run
    directory as it was (a ``.lock`` it had to create for the decision goes again).
    """
    if cache_dir is not None:
        cache_dir = os.path.abspath(cache_dir)  # what meta.json and a bootstrap run record
        check_cache_flag(Path(cache_dir))
    with graceful_stop():  # a signal from here on stops the run once it is running again
        run_dir = RunDir.open(out, writer=True)
        try:
            if run_dir.status == "completed" and designs is None:
                logging.getLogger("cosil").info(f"{out}: the run is already complete")
                return None
            session = _continue(run_dir, interactive, restart, designs, cache_dir)
            session.execute()
            return session
        except RunDirError as exc:
            raise _disk_full_hint(run_dir, exc) from None
        finally:
            close_run_logger()  # also when it refused or failed before execute() closed it
            run_dir.release()


def _continue(
    run_dir: RunDir,
    interactive: bool | None,
    restart: bool,
    designs: int | None,
    cache_dir: str | None,
) -> Session:
    """The session that continues ``run_dir``, restored (or started over) and recorded."""
    recorded, config, checkpoint, rejected = _decide(run_dir, designs, cache_dir, restart)
    run_dir.start_writing()
    session = Session(run_dir, config, interactive)
    for path, why in rejected:
        session.logger.warning(f"skipping checkpoint {path.name}: {why}; fell back to an older one")
    if checkpoint is None:
        try:
            _start_over(session, restart)
        except (StoppedBySignal, KeyboardInterrupt) as exc:
            _mark_stopped(run_dir, exc, config.robot)
            raise
    else:
        session.restore(checkpoint)
    _extend(run_dir, recorded, session, designs)
    extra = None if cache_dir is None else {"cache_dir": cache_dir}
    run_dir.record_resume(from_step=session.run.progress.episode, extra=extra)
    return session


def _decide(
    run_dir: RunDir, designs: int | None, cache_dir: str | None, restart: bool
) -> tuple[CoDesignConfig, CoDesignConfig, Checkpoint | None, list[tuple[Path, str]]]:
    """What ``resume`` continues from: the recorded config, the config to run (another cache
    folder), the checkpoint (None: start over) and the checkpoints passed over, with why.
    Every check that can refuse is here, before the run is touched."""
    if cache_dir is not None:
        make_cache_flag(Path(cache_dir))  # once the run is known to exist
    recorded = _config_of(run_dir, designs)
    config = recorded if cache_dir is None else recorded.replace(cache_dir=cache_dir)
    _check_designs(run_dir, designs)
    check_memory(config)
    checkpoint, rejected = choose_checkpoint(run_dir, config, restart)
    if checkpoint is not None:
        check_config(run_dir, checkpoint)
    if _needs_cache(config, checkpoint):
        from_file = cache_dir is None and recorded.bookkeeping.cache_dir
        ensure_cache(config, run_dir.config_path if from_file else None)
    return recorded, config, checkpoint, rejected


def _disk_full_hint(run_dir: RunDir, exc: RunDirError) -> RunDirError:
    """``exc``, and for a full disk what continues the run once there is room: a run that
    failed before its first checkpoint can only start over."""
    if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
        return exc
    if any(run_dir.checkpoints_dir.glob("ckpt-*.cosil")):
        how = f"`cosil resume {run_dir.path}`"
    else:
        how = (
            f"`cosil resume {run_dir.path} --restart` (it failed before its first checkpoint, "
            "so it starts over)"
        )
    return RunDirError(f"{exc}; free some space, then continue with {how}", exc.path, exc.errno)


def _mark_stopped(run_dir: RunDir, exc: BaseException, robot: str) -> None:
    """Stopped outside a session's loop (in the shared bootstrap, or a Ctrl-C it did not turn
    into a checkpoint): the run's last checkpoint stands and resume continues from it."""
    run_dir.set_status("stopped", f"{str(exc) or 'aborted'}; {resume_hint(robot)}")


def _config_of(run_dir: RunDir, designs: int | None) -> CoDesignConfig:
    try:
        values = run_dir.config
    except (OSError, ValueError) as exc:
        raise RunDirError(f"{run_dir.config_path} is unreadable: {exc}", run_dir.path) from None
    if not isinstance(values, dict):
        raise ValueError(f"{run_dir.config_path} holds {type(values).__name__}; allowed: a dict")
    if designs is not None:
        values = {**values, "designs": designs}
    # A run made by an older cosil (e.g. before surrogate_states) goes on as it began.
    values = BEFORE_FIELD | values
    try:
        return CoDesignConfig.from_dict(values)
    except ValueError as exc:
        raise ValueError(f"{run_dir.config_path}: {exc}") from None


def _needs_cache(config: CoDesignConfig, checkpoint: Checkpoint | None) -> bool:
    """Whether continuing reads the cache: to start over (expert, shared bootstrap), or for
    the expert demonstrations a checkpoint made before them lacks."""
    if checkpoint is not None:
        return config.uses_imitation and checkpoint.state["demos"] is None
    shared = config.schedule.bootstrap_designs > 0 and config.bookkeeping.share_bootstrap
    return config.uses_imitation or shared


def _start_over(session: Session, restart: bool) -> None:
    """Start afresh (no checkpoint was written yet, or the user asked): drop the rows."""
    run_dir, rows = session.run_dir, session.episodes.n_rows
    if rows:  # asked for, or killed before its first checkpoint: nothing could continue them
        why = "as asked" if restart else "(no checkpoint was written yet)"
        session.logger.warning(f"starting from episode 0 {why}: {rows} episode rows dropped")
    session.episodes.truncate_to(0)
    session.design_log.truncate_to(0)
    session.diagnostics.truncate_to(0)
    bootstrap = prepare_bootstrap(session.config)
    if bootstrap is not None:
        # The bootstrap ran as a run of its own, with the logger: point it back at this run.
        session.logger = setup_run_logger(run_dir.log_path)
        session.adopt_bootstrap(*bootstrap)


def _check_designs(run_dir: RunDir, designs: int | None) -> None:
    current = run_dir.config.get("designs")
    if designs is not None and isinstance(current, int) and designs < current:
        raise ValueError(
            f"designs = {designs} is not allowed: the run already has designs = {current}; "
            "--designs only extends a run"
        )


def _extend(
    run_dir: RunDir, recorded: CoDesignConfig, session: Session, designs: int | None
) -> None:
    """Record ``designs`` in config.json (``recorded``: its config, without a --cache-dir of
    this process) and meta.json; the run goes on to the new total."""
    if designs is None or designs == run_dir.config["designs"]:
        return
    old = run_dir.config["designs"]
    meta = run_dir.meta
    meta.setdefault("extensions", []).append({"designs": designs, "from": old})
    run_dir.write_json(run_dir.meta_path, meta)
    run_dir.write_json(run_dir.config_path, recorded.to_dict())
    session.logger.info(f"extended from {old} to {designs} optimised designs, as asked")


def load_state(out: str | Path) -> dict[str, np.ndarray]:
    """The newest checkpoint's state tree of a run (for analysis and tests)."""
    latest = CheckpointManager(Path(out), read_only=True).load_latest()
    if latest is None:
        raise ValueError(f"{out} has no valid checkpoint")
    return latest[1]


# ----------------------------------------------------------------- shared between runs
def prepare_bootstrap(config: CoDesignConfig) -> tuple[Path, Checkpoint] | None:
    """The finished shared bootstrap run of ``config`` (computed, continued or rebuilt as
    needed) and its verified final checkpoint; None when the run does not share one."""
    if config.schedule.bootstrap_designs == 0 or not config.bookkeeping.share_bootstrap:
        return None
    path, want = bootstrap_dir(config), bootstrap_config(config)
    log = logging.getLogger("cosil").warning
    with locked(path):
        for _attempt in range(2):
            if not path.exists():
                _stop_if_stopped(train(want, path, interactive=False))
            try:
                return path, _finished_bootstrap(path, want)
            except UnusableEntry as exc:  # not a lock held elsewhere, nor a full disk
                set_aside(path, str(exc), log)
                last = exc
    raise RunDirError(f"the shared bootstrap {path} could not be built: {last}", path)


class StoppedBySignal(Exception):
    """A signal stopped the shared bootstrap this run was preparing (its checkpoint written):
    the run stops too, rather than going on past the signal."""

    def __init__(self, signal_name: str) -> None:
        super().__init__(f"stopped by {signal_name} while training the shared bootstrap")
        self.signal_name = signal_name


def _stop_if_stopped(session: Session | None) -> None:
    stop = session.stop if session is not None else None
    if stop is not None and stop.stop_requested and session.run_dir.status != "completed":
        raise StoppedBySignal(stop.signal_name or "a signal")


class UnusableEntry(ValueError):
    """A cache entry that can never be used (wrong settings, no usable checkpoint)."""


def _finished_bootstrap(path: Path, want: CoDesignConfig) -> Checkpoint:
    try:
        run_dir = RunDir.open(path)
        values = run_dir.config
        if not isinstance(values, dict):  # from_dict of a list raises a TypeError
            raise ValueError(f"it holds a {type(values).__name__}, not an object")
        have = CoDesignConfig.from_dict(values)
    except (OSError, ValueError, RunDirError) as exc:
        raise UnusableEntry(f"its config.json is unusable: {exc}") from None
    if key_values(have, "bootstrap") != key_values(want, "bootstrap"):
        raise UnusableEntry("its config does not match its key")
    try:
        status = run_dir.status
    except UnreadableFile as exc:  # a FIFO, a device, not text: damage, as any other
        raise UnusableEntry(f"its status is unreadable: {exc}") from None
    if status != "completed":
        try:
            _stop_if_stopped(resume(path, interactive=False))
        except NoUsableCheckpoint as exc:
            raise UnusableEntry(str(exc)) from None
        if run_dir.status != "completed":  # stopped (a signal): the run stops with it
            raise RunDirError(f"the shared bootstrap {path} was stopped; run again to go on", path)
    agent = learner_for(want).init_expert(jax.random.PRNGKey(0))  # what an adopter restores
    try:
        checkpoint, rejected = usable_checkpoint(path, want.schedule.buffer_capacity, agent=agent)
    except RunDirError as exc:  # buffers/P a link or a file; a full disk is no damage
        if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EIO):
            raise
        raise UnusableEntry(f"its buffers are unusable: {exc}") from None
    if checkpoint is None or not checkpoint.state["progress"]["done"]:
        raise UnusableEntry(f"no usable final checkpoint ({rejected})")
    try:
        check_adoptable(path, checkpoint.meta, checkpoint.state["designs"])  # what adopt copies
    except BadEntry as exc:
        raise UnusableEntry(str(exc)) from None
    return checkpoint


def prepare_shared(config: CoDesignConfig, log: Callable[[str], None] = print) -> list[str]:
    """Compute (or find in the cache) the expert demonstrations and the bootstrap designs of
    ``config``, which other runs with the same robot, seed and settings reuse. Returns the
    cache paths."""
    paths = []
    if config.uses_imitation:
        demos, info = cached_expert(config, log)
        paths.append(info["cache"])
    boot = prepare_bootstrap(config)
    if boot is not None:
        paths.append(str(boot[0]))
    return paths
