"""The probe matrix: every file and folder of a finished run and of the expert cache, under each
mutation a probe of hostile and broken copies used (missing, empty, truncated, garbage, NaN, a
wrong type or width, huge, a FIFO, a character device, a link to a file or a folder, a file for
a folder and the reverse), read by each command that reads it. Whatever it meets, a command
exits 0 or 2, prints no traceback and at most one error line, naming the path; nothing outside
the run changes and nothing is written through a link. So the next file cosil adds is probed
by default (add it to ``RUN_ENTRIES``).

``report`` is probed through what it reads (:func:`cosil.analysis.discovery.load_runs`, whose
``ValueError`` the command prints as its one error line): drawing its figures is no part of
reading a run and would cost seconds a case. ``video`` reads what ``report`` reads and, beyond
it, the policies: it is probed on those.
"""

from __future__ import annotations

import os
import re
import shutil
import stat
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from test_probe_readers import no_hang

from cosil.analysis.discovery import load_runs
from cosil.cli import main as cli_main
from cosil.coadapt.presets import make_config
from cosil.imitation import Demonstrations
from cosil.runs import cache
from cosil.runs.atomic import RunDirError
from cosil.runs.files import JSON_LIMIT, TABLE_LIMIT
from cosil.runs.lifecycle import train
from cosil.runs.rundir import RunDir

#: What a finished run holds (its newest checkpoint, a chunk and a policy stand for theirs).
RUN_ENTRIES = (
    "config.json", "meta.json", "status", "metrics.csv", "diagnostics.csv", "designs.jsonl",
    "log.txt", "tb", "checkpoints", "buffers", "buffers/P", "policies", "checkpoints/NEWEST",
    "buffers/P/chunk-000000.cosil", "policies/design-0000.cosil",
)  # fmt: skip
#: Entries each command reads (``resume`` reads them all).
READS = {
    "report": (
        "config.json",
        "meta.json",
        "status",
        "metrics.csv",
        "diagnostics.csv",
        "designs.jsonl",
    ),
    "video": ("policies", "policies/design-0000.cosil"),
}


def _rewrite(path: Path, change: Callable[[bytes], bytes]) -> None:
    data = path.read_bytes()
    path.unlink()
    path.write_bytes(change(data))


def _clear(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink()


def _nan(data: bytes) -> bytes:
    return re.sub(rb"-?\d+\.\d+", b"NaN", data, count=3)


def _wrong(path: Path, data: bytes) -> bytes:
    """A value of the wrong type or width, as the file's kind holds one."""
    if path.suffix == ".json":
        return b'[1, "two"]\n'
    if path.suffix == ".jsonl":
        return re.sub(rb'"design": \[', b'"design": [0.5, ', data, count=1)
    if path.suffix == ".csv":
        return data + b"1,4\n"
    return data[: len(data) // 2] + b"\x00" * 64 + data[len(data) // 2 :]


def _huge(path: Path) -> int:
    """Beyond the size cap of a file cosil reads whole; a file it streams (a checkpoint, a
    chunk, a policy: digests checked block by block) 64 MiB of nothing."""
    if path.suffix == ".cosil":
        return 64 << 20
    return (TABLE_LIMIT if path.suffix in (".csv", ".jsonl", ".txt") else JSON_LIMIT) + 1


def _link_to(path: Path, victims: Path, folder: bool) -> None:
    victim = victims / path.name
    if path.is_dir():
        shutil.copytree(path, victim)
    elif folder:
        victim.mkdir()
    else:
        shutil.copyfile(path, victim)
    _clear(path)
    path.symlink_to(victim, target_is_directory=folder)


def _swap_kind(path: Path) -> None:
    """A file where a folder was, a folder where a file was."""
    folder = path.is_dir()
    _clear(path)
    if folder:
        path.write_text("a file where a folder belongs\n")
    else:
        path.mkdir()
        (path / "inside").write_text("x\n")


def _device(path: Path) -> None:
    _clear(path)
    os.mknod(path, stat.S_IFCHR | 0o644, os.makedev(1, 5))  # /dev/zero


def mutate(path: Path, how: str, victims: Path) -> None:
    """Apply mutation ``how`` to ``path`` (links point into ``victims``, outside the run)."""
    files = {
        "empty": lambda: _rewrite(path, lambda _d: b""),
        "truncated": lambda: _rewrite(path, lambda d: d[: len(d) // 2]),
        "garbage": lambda: _rewrite(path, lambda _d: b"\x00\xff garbage \xfe\n" * 8),
        "nan": lambda: _rewrite(path, _nan),
        "wrong": lambda: _rewrite(path, lambda d: _wrong(path, d)),
        "huge": lambda: os.truncate(path, _huge(path)),  # sparse: no disk, no time
    }
    if how == "missing":
        _clear(path)
    elif how in files:
        if path.is_dir():
            for child in sorted(path.iterdir()):
                _clear(child)  # a folder's "empty"; the other file mutations: its files
        else:
            files[how]()
    elif how == "fifo":
        _clear(path)
        os.mkfifo(path)
    elif how == "device":
        _device(path)
    elif how in ("link-file", "link-folder"):
        _link_to(path, victims, how == "link-folder")
    elif how == "swap-kind":
        _swap_kind(path)
    else:
        raise AssertionError(how)


MUTATIONS = (
    "missing", "empty", "truncated", "garbage", "nan", "wrong", "huge", "fifo", "device",
    "link-file", "link-folder", "swap-kind",
)  # fmt: skip
FOLDER_MUTATIONS = ("missing", "empty", "fifo", "device", "link-file", "link-folder", "swap-kind")


def snapshot(root: Path) -> dict[str, bytes | str]:
    """Every entry under ``root`` (links not followed): what a command must leave alone."""
    out: dict[str, bytes | str] = {}
    for p in sorted(root.rglob("*")):
        info = p.lstat()
        key = str(p.relative_to(root))
        if stat.S_ISLNK(info.st_mode):
            out[key] = f"link {os.readlink(p)}"
        elif stat.S_ISREG(info.st_mode):
            out[key] = p.read_bytes() if info.st_size < 1 << 24 else f"{info.st_size} bytes"
        else:
            out[key] = stat.filemode(info.st_mode)
    return out


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("finished")
    config = make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(tmp / "cache"))
    train(config.replace(designs=1, share_bootstrap=False), tmp / "run", interactive=False)
    return tmp / "run"


def prepared(finished: Path, tmp_path: Path, entry: str, how: str) -> tuple[Path, Path]:
    run, victims = tmp_path / "run", tmp_path / "victims"
    shutil.copytree(finished, run, ignore=shutil.ignore_patterns(".lock"))
    victims.mkdir()
    RunDir(run).set_status("running")  # so that resume has work to do
    if entry == "checkpoints/NEWEST":
        entry = f"checkpoints/{sorted(os.listdir(run / 'checkpoints'))[-1]}"
    path = run / entry
    if how not in FOLDER_MUTATIONS and path.is_dir():
        pytest.skip(f"{how}: a file's mutation")
    if how == "nan" and path.suffix not in (".csv", ".json", ".jsonl"):
        pytest.skip("nan: a mutation of text")
    try:
        mutate(path, how, victims)
    except PermissionError:
        pytest.skip(f"{how} needs privileges here")
    return run, victims


def cases() -> list[tuple[str, str, str]]:
    out = [(e, m, "resume") for e in RUN_ENTRIES for m in MUTATIONS]
    out += [(e, m, c) for c, entries in READS.items() for e in entries for m in MUTATIONS]
    return out


def check_error(err: str, code: int, entry: str) -> None:
    assert code in (0, 2), err
    assert "Traceback" not in err, err
    errors = [line for line in err.splitlines() if line.startswith("cosil: error:")]
    assert len(errors) == (code == 2), err
    if errors:
        names = {Path(entry).name, Path(entry).parent.name, "checkpoint"} - {""}
        assert any(n in errors[0] for n in names), errors[0]


@pytest.mark.parametrize(("entry", "how", "command"), cases())
def test_probe(finished, tmp_path, capsys, monkeypatch, entry, how, command) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    run, victims = prepared(finished, tmp_path, entry, how)
    outside = snapshot(tmp_path / "victims") | {"finished": str(snapshot(finished))}
    with no_hang(60):
        if command == "report":
            try:
                load_runs([run])
                code, err = 0, ""
            except (ValueError, RunDirError) as exc:
                code, err = 2, f"cosil: error: {exc}"
        else:
            argv = {
                "resume": ["resume", str(run)],
                "video": ["video", str(run), "--design", "0", "--steps", "2", "--out"],
            }[command]
            if command == "video":
                argv.append(str(tmp_path / "v.gif"))
            code = cli_main(argv)
            err = capsys.readouterr().err
    check_error(err, code, entry)
    after = snapshot(tmp_path / "victims") | {"finished": str(snapshot(finished))}
    assert after == outside  # nothing written through a link, nothing outside the run
    assert not (tmp_path / "xdg" / "cosil").exists()  # no cache made for a run needing none


CACHE_MUTATIONS = tuple(m for m in MUTATIONS if m != "nan")


@pytest.mark.parametrize("how", CACHE_MUTATIONS)
def test_probe_the_expert_cache(tmp_path, monkeypatch, how) -> None:
    """An expert entry under each mutation is set aside and rebuilt, or refused naming it:
    never waited on, never used, never written through."""
    config = make_config("halfcheetah", "cosil", "smoke", cache_dir=str(tmp_path / "c"))
    path = cache.expert_cache_path(config)
    width = 5
    monkeypatch.setattr(cache, "make_env", lambda _c: type("E", (), {"feature_dim": width})())
    good = Demonstrations([np.ones((3, width))], [1.0])
    monkeypatch.setattr(cache, "train_expert", lambda *_a, **_k: (good, {"demo_returns": [1.0]}))
    cache.cached_expert(config, log=lambda _m: None)  # a good entry, then damaged
    victims = tmp_path / "victims"
    victims.mkdir()
    try:
        mutate(path, how, victims)
    except PermissionError:
        pytest.skip(f"{how} needs privileges here")
    before = snapshot(victims)
    with no_hang(30):
        try:
            demos, _ = cache.cached_expert(config, log=lambda _m: None)
        except RunDirError as exc:
            assert path.name in str(exc) or "experts" in str(exc), exc
        else:
            np.testing.assert_array_equal(demos.episodes[0], good.episodes[0])
    assert snapshot(victims) == before
