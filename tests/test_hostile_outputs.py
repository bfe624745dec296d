"""What cosil writes outside a run, under hostile conditions: an ``--out`` that is a link, a
full disk while a video is written, a policy file of another robot. Each is one error line
naming the path; nothing is written through a link, no unplayable video is left behind."""

from __future__ import annotations

import errno
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_probe_readers import error_of

from cosil.analysis import video
from cosil.cli import main as cli_main
from cosil.coadapt.presets import make_config
from cosil.runs.atomic import RunDirError
from cosil.runs.lifecycle import train

FRAMES = [np.zeros((32, 32, 3), np.uint8)] * 3


def test_demo_never_writes_through_a_linked_out_folder(tmp_path, capsys) -> None:
    victim = tmp_path / "V"
    victim.mkdir()
    (tmp_path / "D").symlink_to(victim)
    argv = ["demo", "halfcheetah", "--designs", "1", "--steps", "2", "--out"]
    err = error_of(capsys, [*argv, str(tmp_path / "D")])
    assert "--out" in err and "symbolic link" in err
    assert list(victim.iterdir()) == []


def test_train_names_a_linked_out_folder_a_link(tmp_path, capsys) -> None:
    victim = tmp_path / "V"
    victim.mkdir()
    (tmp_path / "R").symlink_to(victim)
    argv = ["train", "halfcheetah", "--preset", "smoke", "--out", str(tmp_path / "R")]
    err = error_of(capsys, [*argv, "--cache-dir", str(tmp_path / "c")])
    assert "is a symbolic link" in err and "not a directory" not in err
    assert list(victim.iterdir()) == []


def full_disk(path: Path, *_args: object) -> None:
    path.write_bytes(b"\0" * 10)  # what ffmpeg wrote before the disk filled
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_while_writing_a_video_is_one_error_and_leaves_nothing(
    tmp_path, monkeypatch
) -> None:
    monkeypatch.setattr(video, "_write_mp4", full_disk)
    monkeypatch.setattr(video, "_write_gif", full_disk)
    with pytest.raises(RunDirError, match="disk full") as caught:
        video.write_video(tmp_path / "v.mp4", FRAMES, 20.0)
    assert "imageio-ffmpeg" not in str(caught.value)
    assert list(tmp_path.iterdir()) == []


def test_an_mp4_cut_off_by_ffmpeg_is_never_left_in_place(tmp_path, monkeypatch) -> None:
    def cut_off(path: Path, *_args: object) -> None:
        path.write_bytes(b"\0\0\0\x20ftypisom" + b"\0" * 20 + b"\0\0\x10\0mdat")  # no moov

    monkeypatch.setattr(video, "_write_mp4", cut_off)
    with pytest.warns(RuntimeWarning, match="incomplete MP4"):
        written = video.write_video(tmp_path / "v.mp4", FRAMES, 20.0)
    assert written == tmp_path / "v.gif"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.gif"]


def test_a_whole_mp4_passes_the_completeness_check(tmp_path) -> None:
    written = video.write_video(tmp_path / "v.mp4", FRAMES, 20.0, gif_fallback=False)
    assert video._complete_mp4(written)


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("trained")
    config = make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(tmp / "cache"))
    train(config.replace(designs=0, share_bootstrap=False), tmp / "run", interactive=False)
    return tmp / "run"


def test_video_refuses_a_negative_seed_and_steps_beyond_memory(trained, tmp_path, capsys):
    out = ["--out", str(tmp_path / "v.gif")]
    with pytest.raises(SystemExit) as exit_:
        cli_main(["video", str(trained), "--seed", "-1", *out])
    assert exit_.value.code == 2 and "--seed: '-1' is not allowed" in capsys.readouterr().err
    err = error_of(capsys, ["video", str(trained), "--steps", str(10**15), *out])
    assert "steps = " in err and "memory" in err
    assert list(tmp_path.iterdir()) == []


def test_video_of_a_policy_of_another_width_names_the_file(trained, tmp_path, capsys) -> None:
    run = tmp_path / "run"
    shutil.copytree(trained, run, ignore=shutil.ignore_patterns(".lock"))
    other = make_config("walker", "coadapt", "smoke", cache_dir=str(tmp_path / "c"))
    train(other.replace(designs=0, share_bootstrap=False), tmp_path / "w", interactive=False)
    for policy in (run / "policies").iterdir():
        shutil.copyfile(tmp_path / "w" / "policies" / policy.name, policy)
    argv = ["video", str(run), "--steps", "3", "--out", str(tmp_path / "v.gif")]
    err = error_of(capsys, argv)
    assert "policies/design-" in err and "not this robot's policy" in err
    assert not (tmp_path / "v.gif").exists()
