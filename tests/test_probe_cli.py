"""Probes of the command line: a path name too long for the file system leaves nothing behind,
a seed range of a hundred billion is refused at once, and sizes out of range are refused
before any work."""

from __future__ import annotations

from pathlib import Path

import pytest
from test_probe_readers import error_of, no_hang

from cosil.cli import main as cli_main
from cosil.sweep.plan import parse_seeds

LONG = "x" * 300


def test_a_run_out_with_a_300_character_name_leaves_no_directories(tmp_path, capsys) -> None:
    out = tmp_path / "a" / "b" / LONG
    argv = ["train", "halfcheetah", "--preset", "smoke", "--out", str(out)]
    err = error_of(capsys, argv)
    assert "--out" in err and "300 bytes" in err
    assert not (tmp_path / "a").exists()


@pytest.mark.parametrize("command", ["report", "sweep"])
def test_other_outs_with_a_300_character_name_leave_nothing(tmp_path, capsys, command) -> None:
    out = tmp_path / "a" / LONG
    if command == "report":
        (tmp_path / "run").mkdir()
        argv = ["report", str(tmp_path / "run"), "--out", str(out)]
    else:
        argv = ["sweep", "--robots", "halfcheetah", "--methods", "coadapt", "--seeds", "0"]
        argv += ["--preset", "smoke", "--out", str(out)]
    err = error_of(capsys, argv)
    assert "300 bytes" in err
    assert not (tmp_path / "a").exists()


def test_a_seed_range_of_a_hundred_billion_is_refused_at_once(tmp_path, capsys) -> None:
    with no_hang(20):
        with pytest.raises(ValueError, match="at most 10000 seeds"):
            parse_seeds(["0-100000000000"])
        with pytest.raises(ValueError, match="at most 10000 seeds"):
            parse_seeds(["0-" + "9" * 40])
        assert parse_seeds(["0-2", "1", "5"]) == [0, 1, 2, 5]
        argv = ["sweep", "--robots", "halfcheetah", "--methods", "coadapt"]
        argv += ["--seeds", "0-100000000000", "--out", str(tmp_path / "s"), "--dry-run"]
        err = error_of(capsys, argv)
    assert "seeds" in err and not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    ("flag", "value"),
    [("--video-steps", "-1"), ("--video-steps", "0"), ("--tile", "100000x100000"),
     ("--video-size", "9000x16"), ("--strip-designs", "-3")],
)  # fmt: skip
def test_report_sizes_out_of_range_are_refused(tmp_path, capsys, flag, value) -> None:
    (tmp_path / "run").mkdir()
    with pytest.raises(SystemExit) as exc:
        cli_main(["report", str(tmp_path / "run"), "--out", str(tmp_path / "r"), flag, value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert flag in err and "allowed" in err
    assert not Path(tmp_path / "r").exists()
