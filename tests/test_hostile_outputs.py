"""What cosil writes outside a run, under hostile conditions: an ``--out`` that is a link, a
full disk while a video is written, a policy file of another robot. Each is one error line
naming the path; nothing is written through a link, no unplayable video is left behind."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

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
    # policy_io refuses the walker policy's own design first (4 values, not HalfCheetah's 6)
    assert "policies/design-0000.cosil: halfcheetah: a design has 6 values" in err
    assert not (tmp_path / "v.gif").exists()


# ----------------------------------------------------------------- a report on a full disk
#: A rendering report of the trained run, as small as it gets.
REPORT_FLAGS = ["--tile", "64x48", "--strip-designs", "1", "--video-steps", "4"]
REPORT_FLAGS += ["--video-size", "64x48", "--bootstrap-reps", "100"]
#: A report already in its folder (what a failed report must leave as it was), beside a file
#: of the user's.
OLD_REPORT = {
    "index.html": b"<html>the old report</html>\n",
    "report.json": b'{"old": true}\n',
    "halfcheetah-sorted.png": b"\x89PNG\r\n\x1a\n the old figure",
    "halfcheetah-coadapt-strip.png": b"\x89PNG\r\n\x1a\n the old strip",
    "halfcheetah-coadapt-best.gif": b"GIF89a the old clip",
    "mine.txt": b"keep me\n",
}


@pytest.fixture
def drawn_quickly(monkeypatch) -> None:
    """The report's pictures without their pixels: Matplotlib's drawing, the strip's and the
    video's MuJoCo renders (seconds each) stand in as blank frames; every file is written
    through the report's own writers, which are what is tested."""
    from matplotlib.figure import Figure

    from cosil.analysis import strip

    monkeypatch.setattr(Figure, "savefig", lambda _fig, buf, **_k: buf.write(b"\x89PNG\r\n\x1a\n"))
    blank = (np.zeros((48, 64, 3), np.uint8), np.ones((48, 64), bool))  # a frame, its robot
    monkeypatch.setattr(strip, "_render", lambda *_a: blank)
    monkeypatch.setattr(video, "rollout_frames", lambda *_a, **_k: (FRAMES, 20.0))


def old_report(out: Path) -> dict[str, bytes]:
    out.mkdir()
    for name, data in OLD_REPORT.items():
        (out / name).write_bytes(data)
    return tree(out)


def fills_the_disk(real: Callable[..., Any], name: str) -> Callable[..., Any]:
    """``atomic_write`` whose write of ``name`` fills the disk half way through."""

    def write(path: Path, writer: Callable[..., Any], **kwargs: Any) -> Any:
        if Path(path).name != name:
            return real(path, writer, **kwargs)

        def half(f: Any) -> None:
            f.write(b"\x89PNG\r\n\x1a\n half a file")
            raise OSError(errno.ENOSPC, "No space left on device")

        return real(path, half, **kwargs)

    return write


def tree(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*"))}


@pytest.mark.parametrize(
    "where",
    ["halfcheetah-order.png", "halfcheetah-coadapt-strip.png", "video", "index.html"],
)
def test_a_full_disk_while_a_report_renders_is_one_error_and_the_old_report_stays(
    trained, drawn_quickly, tmp_path, capsys, monkeypatch, where
) -> None:
    from cosil.analysis import plots, strip
    from cosil.runs import atomic

    out = tmp_path / "report"
    before = old_report(out)
    if where == "video":
        monkeypatch.setattr(video, "_write_mp4", full_disk)
        monkeypatch.setattr(video, "_write_gif", full_disk)
        named = out / "halfcheetah-coadapt-best.mp4"
    else:
        for module in (plots, strip, atomic):  # the figures', the strip's, the page's writes
            monkeypatch.setattr(module, "atomic_write", fills_the_disk(atomic.atomic_write, where))
        named = out / where
    err = error_of(capsys, ["report", str(trained), "--out", str(out), *REPORT_FLAGS])
    assert err.count("cosil: error:") == 1 and f"cannot write {named}: disk full" in err, err
    assert "imageio-ffmpeg" not in err and "not made" not in err and "note:" not in err
    assert tree(out) == before  # the old report whole; no half file, no stage left behind


def test_a_report_replaces_the_old_one_whole(trained, drawn_quickly, tmp_path, capsys) -> None:
    out = tmp_path / "report"
    before = old_report(out)
    assert cli_main(["report", str(trained), "--out", str(out), *REPORT_FLAGS]) == 0
    after = tree(out)
    assert after["mine.txt"] == before["mine.txt"]  # not the report's: left alone
    assert "halfcheetah-coadapt-best.gif" not in after  # the new clip is an MP4: the GIF goes
    assert video._complete_mp4(out / "halfcheetah-coadapt-best.mp4")
    for name in ("index.html", "report.json", "halfcheetah-sorted.png"):
        assert after[name] != before[name], name
    assert not [name for name in after if name.startswith(".")]  # no stage left behind


def test_a_killed_reports_stage_is_removed_by_the_next_report_and_nothing_else(tmp_path) -> None:
    from cosil.analysis.report_stage import _stage_prefix, staged

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out, victim = tmp_path / "out", tmp_path / "victim"
    victim.mkdir()
    (victim / "keep").write_text("mine")
    abandoned = out / f"{_stage_prefix()}{dead.pid}-abc123"
    abandoned.mkdir(parents=True)
    (abandoned / "fig.png").write_bytes(b"half")
    live = out / f"{_stage_prefix()}{os.getpid()}-def456"  # a report still writing
    live.mkdir()
    (out / f"{_stage_prefix()}{dead.pid}-link99").symlink_to(victim)
    (out / f"{_stage_prefix()}{dead.pid}-file00").write_text("not a stage")
    (out / ".report-otherhost-1-ghi789").mkdir()  # another host's: its pids are not ours
    with staged(out) as stage:
        (stage / "index.html").write_text("<html></html>")
    assert not abandoned.exists()
    assert live.is_dir() and (out / ".report-otherhost-1-ghi789").is_dir()
    assert (out / f"{_stage_prefix()}{dead.pid}-link99").is_symlink()
    assert (victim / "keep").read_text() == "mine"
    assert (out / f"{_stage_prefix()}{dead.pid}-file00").read_text() == "not a stage"
    assert (out / "index.html").is_file()
