"""The probe matrix of :mod:`test_probe_matrix`, extended to what a finished smoke sweep holds:
its manifest, lock, job logs and results, summary tables, the run inside it, its ``.cache``
and the shared bootstrap entry there. Each entry, under each of the matrix's mutations, is read
by each command that reads it: ``cosil sweep`` continuing the same ``--out``, ``cosil report``
of the sweep folder, ``cosil train`` with ``--cache-dir`` holding the mutated bootstrap entry.
Whatever it meets, a command exits 0 or 2, prints no traceback and at most one error line,
naming the path; nothing outside the folder under test changes, nothing is written through a
link, and a damaged bootstrap entry is never adopted.

The sweep is built once, in this process: its jobs run inline (:func:`inline_spawn`), not in
child processes that would each import JAX and compile again. ``report`` is probed through
what it reads (:func:`cosil.analysis.discovery.load_runs`), as in the run matrix; ``train``
through what it reads of the cache, :func:`cosil.runs.lifecycle.prepare_bootstrap`, which
checks all that the adopting run copies (a whole ``cosil train`` costs half a second a case).
An entry it sets aside is not rebuilt here (a bootstrap training costs seconds): the case ends
there, with nothing left under the entry's name. Two cases at the end run ``cosil train`` end
to end, a rebuild (a copy of the intact entry) included.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import os
import re
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from test_probe_matrix import FOLDER_MUTATIONS, MUTATIONS, RUN_ENTRIES, mutate, snapshot
from test_probe_readers import no_hang

from cosil.analysis.discovery import load_runs
from cosil.cli import main as cli_main
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.presets import make_config
from cosil.runs import lifecycle
from cosil.runs.atomic import RunDirError
from cosil.runs.cache import bootstrap_dir
from cosil.runs.checkpoint import read_meta
from cosil.runs.lifecycle import prepare_bootstrap
from cosil.sweep import engines, spawn
from cosil.sweep.jobs import Job
from cosil.sweep.worker import worker_main

RUN, GROUP = "halfcheetah-coadapt-seed0", "halfcheetah-seed0"
#: The smallest sweep the tests run: one smoke run of the shared bootstrap design alone.
GRID = ["--robots", "halfcheetah", "--methods", "coadapt", "--seeds", "0", "--preset", "smoke"]
GRID += ["--designs", "0", "--parallel", "1"]
#: ``BOOT`` stands for the shared bootstrap entry, ``.cache/bootstrap/<key>``.
BOOT = "BOOT"
#: Entries each command reads (a job log and a job result stand for theirs). A continuation of
#: the finished sweep: its records and the run's state (the job logs and results of earlier
#: attempts are kept, a new attempt writes its own;
#: no bootstrap entry is read, as every run is completed; a run it resumes reads the rest of
#: the run, as the run matrix probes). The report: what it finds outside hidden folders.
#: ``train``: the shared bootstrap entry, a run directory of its own.
READS = {
    "sweep": (
        "sweep.json", ".sweep", ".sweep/lock", ".sweep/logs", f".sweep/logs/{RUN}.1.log",
        ".sweep/results", f".sweep/results/prepare-{GROUP}.1.json", "summary.csv",
        "summary.json", RUN,
        f"{RUN}/config.json", f"{RUN}/status", f"{RUN}/designs.jsonl", ".cache",
    ),
    "report": (
        "sweep.json", "summary.csv", "summary.json", RUN, f"{RUN}/config.json",
        f"{RUN}/meta.json", f"{RUN}/status", f"{RUN}/metrics.csv", f"{RUN}/diagnostics.csv",
        f"{RUN}/designs.jsonl",
    ),
    "train": (
        ".cache/bootstrap", BOOT, f"{BOOT}.lock", f"{BOOT}/.lock",
        *(f"{BOOT}/{e}" for e in RUN_ENTRIES),
    ),
}  # fmt: skip


class _Exited:
    """What :class:`cosil.sweep.spawn.Running` asks of a process that has already exited."""

    def __init__(self, returncode: int) -> None:
        self.returncode = returncode

    def poll(self) -> int:
        return self.returncode

    def send_signal(self, _signal: int) -> None:
        pass

    def kill(self) -> None:
        pass


def inline_spawn(job: Job, workers: int | None = None) -> spawn.Running:
    """A job run in this process, its output in its log as a child's would be."""
    log = spawn._open_log(Path(job.log_path))
    start = time.time()
    text = io.TextIOWrapper(log, write_through=True)
    try:
        with contextlib.redirect_stdout(text):
            code = worker_main([json.dumps(job.to_dict())])
    finally:
        text.detach()
    return spawn.Running(job, _Exited(code), [], start, log)


def bootstrap_config(sweep: Path) -> CoDesignConfig:
    """The config of the sweep's run, whose shared bootstrap entry is the sweep's."""
    return make_config(
        "halfcheetah", "coadapt", "smoke", 0, designs=0, cache_dir=str(sweep / ".cache")
    )


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A finished smoke sweep, built once."""
    out = tmp_path_factory.mktemp("finished") / "sweep"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(engines, "spawn", inline_spawn)
        assert cli_main(["sweep", *GRID, "--out", str(out)]) == 0
    assert bootstrap_dir(bootstrap_config(out)).is_dir()
    return out


def resolve(sweep: Path, entry: str) -> Path:
    """The path ``entry`` names in ``sweep`` (``BOOT``: the bootstrap entry; ``NEWEST``: the
    newest checkpoint)."""
    if entry.startswith(BOOT):
        entry = str(bootstrap_dir(bootstrap_config(sweep)).relative_to(sweep)) + entry[len(BOOT) :]
    if entry.endswith("/NEWEST"):
        folder = entry[: -len("/NEWEST")]
        entry = f"{folder}/{sorted(os.listdir(sweep / folder))[-1]}"
    return sweep / entry


def prepared(
    finished: Path, tmp_path: Path, entry: str, how: str, name: str
) -> tuple[Path, Path, Path]:
    """A copy of the sweep (of what ``name`` reads of it) with ``entry`` mutated: the copy, the
    victims' folder (outside it, where links point) and the mutated path."""
    built = resolve(finished, entry)
    if how not in FOLDER_MUTATIONS and built.is_dir():
        pytest.skip(f"{how}: a file's mutation")
    if how == "nan" and built.suffix not in (".csv", ".json", ".jsonl"):
        pytest.skip("nan: a mutation of text")
    if how in ("truncated", "garbage", "nan", "wrong") and built.stat().st_size == 0:
        pytest.skip(f"{how}: the file is empty (the lock files)")
    sweep, victims = tmp_path / "sweep", tmp_path / "victims"
    if name == "train":
        shutil.copytree(finished / ".cache", sweep / ".cache", symlinks=True)
    else:
        hidden = shutil.ignore_patterns(".sweep", ".cache") if name == "report" else None
        shutil.copytree(finished, sweep, symlinks=True, ignore=hidden)
    victims.mkdir()
    path = sweep / built.relative_to(finished)
    try:
        mutate(path, how, victims)
    except PermissionError:
        pytest.skip(f"{how} needs privileges here")
    return sweep, victims, path


def cases() -> list[tuple[str, str, str]]:
    return [(e, m, c) for c, entries in READS.items() for e in entries for m in MUTATIONS]


def check_error(out: str, code: int, path: Path) -> None:
    assert code in (0, 2), out
    assert "Traceback" not in out, out
    errors = [line for line in out.splitlines() if line.startswith("cosil: error:")]
    assert len(errors) == (code == 2), out
    if errors:
        names = {path.name, path.parent.name, "checkpoint"} - {""}
        assert any(n in errors[0] for n in names), errors[0]


def plain_bytes(path: Path) -> bytes | None:
    """The bytes of ``path`` if it is a regular file (not through a link)."""
    return path.read_bytes() if path.is_file() and not path.is_symlink() else None


def stamps(root: Path) -> str:
    """Each entry's kind, size and time under ``root``: what the built sweep must keep (cheaper
    than :func:`snapshot` of its checkpoints, read each case)."""
    out = []
    for p in sorted(root.rglob("*")):
        info = p.lstat()
        out.append(f"{p.relative_to(root)} {info.st_mode:o} {info.st_size} {info.st_mtime_ns}")
    return "\n".join(out)


class SetAside(Exception):
    """The bootstrap entry was set aside, to be rebuilt (by a real training: not probed)."""


def set_aside_only(config: Any, out: Any, *args: Any, **kwargs: Any) -> None:
    raise SetAside(out)


def rebuilt_from(finished: Path) -> Callable[..., Any]:
    """``lifecycle.train`` with the rebuild of a bootstrap entry set aside a copy of the intact
    one (a real one trains for seconds); any other training as it is."""
    real, intact = lifecycle.train, resolve(finished, BOOT)

    def train(config: Any, out: Any, *args: Any, **kwargs: Any) -> Any:
        if Path(out).parent.name == "bootstrap":
            shutil.copytree(intact, out, symlinks=True)
            return None
        return real(config, out, *args, **kwargs)

    return train


def adopted(entry: Path) -> dict[str, Any]:
    """What a run adopting the bootstrap entry copies of it: the rows its final checkpoint
    counts, each design's policy, the buffer chunks."""
    meta = read_meta(sorted((entry / "checkpoints").glob("ckpt-*.cosil"))[-1])
    rows = {"metrics.csv": "metrics_rows", "diagnostics.csv": "diagnostics_rows"}
    out: dict[str, Any] = {
        name: (entry / name).read_text().splitlines()[: 1 + meta[key]] for name, key in rows.items()
    }
    out["designs.jsonl"] = (entry / "designs.jsonl").read_text().splitlines()[: meta["design_rows"]]
    for name in ("policies", "buffers/P"):
        out |= {f"{name}/{p.name}": p.read_bytes() for p in sorted((entry / name).iterdir())}
    return out


@functools.cache
def intact(finished: Path) -> dict[str, Any]:
    """What adopting the built sweep's bootstrap entry copies."""
    return adopted(resolve(finished, BOOT))


def command(name: str, sweep: Path, finished: Path, tmp_path: Path, capsys) -> tuple[int, str]:
    """Run command ``name`` on the copy: its exit code and what it printed."""
    if name in ("report", "train"):
        try:  # what each reads (see the module's docstring), its errors as the command's
            if name == "report":
                load_runs([sweep])
            else:
                path, _ = prepare_bootstrap(bootstrap_config(sweep))
                assert adopted(path) == intact(finished)  # never a damaged entry
        except SetAside as aside:  # and train goes on to rebuild it
            assert not os.path.lexists(aside.args[0])  # nothing left there to adopt
        except (ValueError, RunDirError) as exc:
            return 2, f"cosil: error: {exc}"
        return 0, ""
    code = cli_main(["sweep", *GRID, "--out", str(sweep)])
    captured = capsys.readouterr()
    return code, captured.err + captured.out


@pytest.mark.parametrize(("entry", "how", "name"), cases())
def test_probe(finished, tmp_path, capsys, monkeypatch, entry, how, name) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setattr(engines, "spawn", inline_spawn)
    if name == "train":
        monkeypatch.setattr(lifecycle, "train", set_aside_only)
    sweep, victims, path = prepared(finished, tmp_path, entry, how, name)
    outside = snapshot(victims) | {"finished": stamps(finished)}
    record = plain_bytes(sweep / "sweep.json")  # the sweep's record of its invocations
    with no_hang(60):
        code, out = command(name, sweep, finished, tmp_path, capsys)
    after = snapshot(victims) | {"finished": stamps(finished)}
    check_error(out, code, path)
    assert after == outside  # nothing written through a link, nothing outside the sweep
    assert not (tmp_path / "xdg" / "cosil").exists()
    if code == 2 and name == "sweep":  # refused before any work: not even an invocation
        assert plain_bytes(sweep / "sweep.json") == record


def test_an_intact_bootstrap_entry_is_adopted_as_it_is(finished, tmp_path, monkeypatch) -> None:
    """The check of what adoption copies passes the entry the sweep made (else every case
    above would pass through a rebuild, unseen)."""
    monkeypatch.setattr(lifecycle, "train", None)  # nothing is rebuilt
    shutil.copytree(finished / ".cache", tmp_path / ".cache", symlinks=True)
    path, checkpoint = prepare_bootstrap(bootstrap_config(tmp_path))
    assert path == resolve(tmp_path, BOOT) and checkpoint.state["progress"]["done"]
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name, f"{path.name}.lock"]


@pytest.mark.parametrize(
    ("entry", "damage"),
    [
        ("metrics.csv", lambda p: p.unlink()),
        (
            "designs.jsonl",
            lambda p: p.write_text(re.sub(r'"score": [^,]+', '"score": NaN', p.read_text())),
        ),
    ],
    ids=["metrics-missing", "designs-nan"],
)
def test_train_sets_a_damaged_bootstrap_entry_aside_and_adopts_an_intact_one(
    finished, tmp_path, capsys, monkeypatch, entry, damage
) -> None:
    """End to end, ``cosil train --cache-dir`` over an entry a case above found adopted as it
    was, before the entry's check: a traceback, or a damaged row copied into the new run."""
    monkeypatch.setattr(lifecycle, "train", rebuilt_from(finished))
    shutil.copytree(finished / ".cache", tmp_path / ".cache", symlinks=True)
    damage(resolve(tmp_path, f"{BOOT}/{entry}"))
    argv = ["train", "halfcheetah", "--method", "coadapt", "--preset", "smoke", "--seed", "0"]
    argv += ["--designs", "0", "--cache-dir", str(tmp_path / ".cache"), "--out"]
    with pytest.warns(RuntimeWarning, match=f"{entry}.*moved to"), no_hang(60):
        code = cli_main([*argv, str(tmp_path / "new")])
    assert code == 0, capsys.readouterr().err
    new, whole = tmp_path / "new", intact(finished)
    assert (new / "metrics.csv").read_text().splitlines() == whole["metrics.csv"]
    assert (new / "designs.jsonl").read_text().splitlines() == whole["designs.jsonl"]


@pytest.mark.parametrize(
    ("folder", "how"), [("logs", "swap-kind"), ("logs", "link-folder"), ("results", "fifo")]
)
def test_a_sweep_with_runs_to_start_refuses_a_damaged_jobs_folder_before_any_work(
    tmp_path, capsys, folder, how
) -> None:
    """What the finished sweep above never reaches: where a new job writes its log and result.
    A file, a link or a FIFO there is refused before the sweep records anything, not once its
    first job starts."""
    sweep, victims = tmp_path / "sweep", tmp_path / "victims"
    (sweep / ".sweep" / folder).mkdir(parents=True)
    victims.mkdir()
    mutate(sweep / ".sweep" / folder, how, victims)
    before = snapshot(victims)
    with no_hang(60):
        code = cli_main(["sweep", *GRID, "--out", str(sweep)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("cosil: error:") == 1 and f".sweep/{folder}" in err, err
    assert not (sweep / "sweep.json").exists() and snapshot(victims) == before
