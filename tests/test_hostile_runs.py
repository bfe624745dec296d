"""Hostile and broken input to a run while it writes and where it reads its cache: the run
directory swapped for a link mid-run, a FIFO under the cached expert's name, a file where a
run keeps a folder. Each is refused (or set aside) naming the path; nothing is written through
a link, nothing waits forever."""

from __future__ import annotations

import io
import os
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from test_probe_readers import error_of, no_hang

from cosil.coadapt.presets import make_config
from cosil.imitation import Demonstrations
from cosil.runs import cache
from cosil.runs.atomic import RunDirError
from cosil.runs.lifecycle import train
from cosil.runs.rundir import RunDir
from cosil.runs.session import Session


def tree(path: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(path)): p.read_bytes() if p.is_file() else b""
        for p in sorted(path.rglob("*"))
    }


def test_a_run_directory_swapped_for_a_link_mid_run_gets_nothing_written_through_it(
    tmp_path, monkeypatch
) -> None:
    run, victim = tmp_path / "R", tmp_path / "V"
    config = make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(tmp_path / "cache"))
    config = config.replace(share_bootstrap=False)
    save = Session.save_checkpoint
    swapped: list[dict[str, bytes]] = []

    def save_then_swap(self: Session) -> None:
        save(self)
        if not swapped:  # after the first checkpoint: cp -a R V; mv R R.real; ln -s V R
            shutil.copytree(run, victim, symlinks=True)
            run.rename(tmp_path / "R.real")
            run.symlink_to(victim)
            swapped.append(tree(victim))

    monkeypatch.setattr(Session, "save_checkpoint", save_then_swap)
    with pytest.raises(RunDirError, match="was replaced"):
        train(config, run, interactive=False)
    assert tree(victim) == swapped[0]  # not one byte written where the link points
    assert RunDir(tmp_path / "R.real").status == "failed"  # the run's own folder says why


def test_a_run_directory_swapped_for_a_link_gets_no_status_written_through_it(tmp_path):
    run_dir = RunDir.create(tmp_path / "R", {"robot": "x"})
    try:
        victim = tmp_path / "V"
        victim.mkdir()
        (tmp_path / "R").rename(tmp_path / "R.real")
        (tmp_path / "R").symlink_to(victim)
        run_dir.set_status("failed", "gone")
        run_dir.write_json(run_dir.meta_path, {"x": 1})
        with pytest.raises(RunDirError, match="was replaced"):
            run_dir.check()
    finally:
        run_dir.release()
    assert list(victim.iterdir()) == []
    assert RunDir(tmp_path / "R.real").status == "failed"


def test_a_fifo_in_place_of_the_cached_expert_is_set_aside_not_waited_on(
    tmp_path, monkeypatch
) -> None:
    config = make_config("halfcheetah", "cosil", "smoke", cache_dir=str(tmp_path / "c"))
    path = cache.expert_cache_path(config)
    path.parent.mkdir(parents=True)
    os.mkfifo(path)
    rebuilt = Demonstrations([np.ones((3, 4))], [1.0])
    monkeypatch.setattr(cache, "train_expert", lambda *_a, **_k: (rebuilt, {"demo_returns": [1.0]}))
    with no_hang(20), pytest.warns(RuntimeWarning, match="not a regular file"):
        _, info = cache.cached_expert(config, log=lambda _m: None)
    assert not info["cached"]
    assert list(path.parent.glob(f"{path.name}.bad-*"))  # kept aside, not deleted


@pytest.mark.parametrize("name", ["tb", "checkpoints", "buffers", "policies"])
def test_a_file_in_place_of_a_run_folder_is_refused_naming_it(run, capsys, name) -> None:
    shutil.rmtree(run / name, ignore_errors=True)
    (run / name).write_text("not a folder\n")
    RunDir(run).set_status("running")
    err = error_of(capsys, ["resume", str(run)])
    assert f"{run / name} is not a directory" in err
    assert (run / name).read_text() == "not a folder\n"


def test_a_full_disk_before_the_first_checkpoint_says_what_continues_the_run(
    tmp_path, monkeypatch
) -> None:
    import errno

    from cosil.runs.metrics import EpisodeLog

    def disk_full(self, *_a, **_k) -> None:
        raise RunDirError(f"cannot append to {self.path}: disk full", self.path, errno.ENOSPC)

    monkeypatch.setattr(EpisodeLog, "append", disk_full)
    config = make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(tmp_path / "cache"))
    run = tmp_path / "R"
    with pytest.raises(RunDirError, match="disk full; free some space") as caught:
        train(config.replace(share_bootstrap=False), run, interactive=False)
    assert f"cosil resume {run} --restart" in str(caught.value)
    assert "before its first checkpoint" in str(caught.value)
    assert RunDir(run).status == "failed"


def _npz_declaring(shape: tuple[int, ...]) -> bytes:
    """A small deflated .npz whose one array's header declares ``shape`` of float64."""
    member = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        member, {"descr": "<f8", "fortran_order": False, "shape": shape}
    )
    member.write(bytes(4096))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("features.npy", member.getvalue())
    return out.getvalue()


def test_a_cached_expert_declaring_gigabytes_is_refused_before_it_is_inflated(
    tmp_path, monkeypatch
) -> None:
    # 16 GiB declared in a file of a few kB: np.load would allocate it.
    config = make_config("halfcheetah", "cosil", "smoke", cache_dir=str(tmp_path / "c"))
    path = cache.expert_cache_path(config)
    path.parent.mkdir(parents=True)
    path.write_bytes(_npz_declaring((1 << 31, 1)))
    assert path.stat().st_size < 10_000
    rebuilt = Demonstrations([np.ones((3, 4))], [1.0])
    monkeypatch.setattr(cache, "train_expert", lambda *_a, **_k: (rebuilt, {"demo_returns": [1.0]}))
    with no_hang(20), pytest.warns(RuntimeWarning, match="declare 17179869184 bytes or more"):
        _, info = cache.cached_expert(config, log=lambda _m: None)
    assert not info["cached"]
    assert list(path.parent.glob(f"{path.name}.bad-*"))
