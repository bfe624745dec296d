"""Directories cosil creates and writes shared files into (the expert cache's ``experts/``, a
sweep's ``.sweep/results``): a link planted under the directory's name is refused and nothing
is written where it points."""

from __future__ import annotations

import pytest

from cosil.coadapt.presets import make_config
from cosil.runs.atomic import RunDirError
from cosil.runs.cache import cached_expert
from cosil.runs.files import write_in_dir


def test_write_in_dir_creates_the_directory_and_writes(tmp_path):
    write_in_dir(tmp_path / ".sweep" / "results" / "run.json", b"{}\n")
    assert (tmp_path / ".sweep" / "results" / "run.json").read_bytes() == b"{}\n"


def test_write_in_dir_refuses_a_link_in_place_of_the_directory(tmp_path):
    target = tmp_path / "elsewhere"
    target.mkdir()
    (tmp_path / ".sweep").mkdir()
    (tmp_path / ".sweep" / "results").symlink_to(target)
    with pytest.raises(RunDirError, match="link"):
        write_in_dir(tmp_path / ".sweep" / "results" / "run.json", b"{}\n")
    assert list(target.iterdir()) == []


def test_the_expert_cache_never_writes_through_a_linked_experts_dir(tmp_path):
    target = tmp_path / "elsewhere"
    target.mkdir()
    (tmp_path / "cache").mkdir()
    (tmp_path / "cache" / "experts").symlink_to(target)
    config = make_config("halfcheetah", "cosil", "smoke", cache_dir=str(tmp_path / "cache"))
    with pytest.raises(RunDirError, match="link"):
        cached_expert(config, lambda _m: None)
    assert list(target.iterdir()) == []


def test_a_report_never_writes_through_a_linked_out_dir(tmp_path):
    """A colleague's run folder may hold ``report -> ~/somewhere``; ``cosil report RUN --out
    RUN/report`` (as ``make demo`` does) must refuse it before any work."""
    from test_report import fabricate_run

    from cosil.analysis import report

    run = fabricate_run(tmp_path / "runs" / "cosil-s0", "cosil", 0, 2)
    target = tmp_path / "elsewhere"
    target.mkdir()
    (run / "report").symlink_to(target)
    with pytest.raises(ValueError, match="symbolic link"):
        report.build_report([run], run / "report", strips=False, videos=False)
    assert list(target.iterdir()) == []


def test_tensorboard_never_writes_through_a_tb_dir_swapped_for_a_link(tmp_path):
    """The event file is held open from the start: a ``tb`` swapped for a link mid-run gets
    nothing written where it points."""
    import os

    from cosil.runs.metrics import TBWriter

    target = tmp_path / "elsewhere"
    target.mkdir()
    writer = TBWriter(tmp_path / "run" / "tb", flush_secs=1)
    writer.scalar("a", 1.0, 0)
    writer.flush()
    os.rename(tmp_path / "run" / "tb", tmp_path / "run" / "tb-old")
    (tmp_path / "run" / "tb").symlink_to(target)
    for step in range(1, 5):
        writer.scalar("a", float(step), step)
    writer.close()
    assert list(target.iterdir()) == []
    assert len(list((tmp_path / "run" / "tb-old").iterdir())) == 1
