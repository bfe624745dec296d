"""Probes of the files cosil reads: a FIFO, a character device or a link under a run file's
name is one clear error (never a hang, never reading until memory runs out); JSON nested too
deeply for Python's parser is one error line naming the file, never a traceback."""

from __future__ import annotations

import contextlib
import os
import signal
import stat
from pathlib import Path

import pytest

from cosil.cli import main as cli_main
from cosil.runs.files import UnreadableFile, read_bytes, read_json
from cosil.runs.rundir import RunDir


class Hung(BaseException):
    """Not an OSError (a reader's ``except OSError`` would swallow it)."""


@contextlib.contextmanager
def no_hang(seconds: int = 30):
    """Fail (instead of waiting forever) if the body blocks, e.g. in ``open`` of a FIFO."""

    def alarm(*_: object) -> None:
        raise Hung(f"blocked for {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def error_of(capsys, argv: list[str]) -> str:
    with no_hang():
        code = cli_main(argv)
    err = capsys.readouterr().err
    assert code == 2, err  # a refusal, as every command's bad input
    assert "Traceback" not in err, err
    assert err.splitlines()[-1].startswith("cosil: error:"), err  # after the run log's lines
    return err


def report(run: Path, tmp_path: Path) -> list[str]:
    return ["report", str(run), "--out", str(tmp_path / "rep"), "--no-render"]


def replace_with_fifo(path: Path) -> None:
    path.unlink(missing_ok=True)
    os.mkfifo(path)


@pytest.mark.parametrize("name", ["config.json", "status", "metrics.csv", "designs.jsonl"])
def test_a_fifo_under_a_run_file_name_is_an_error_not_a_hang(run, tmp_path, capsys, name):
    replace_with_fifo(run / name)
    err = error_of(capsys, report(run, tmp_path))
    assert name in err and "not a regular file" in err


@pytest.mark.parametrize("name", ["meta.json", "expert.json", "diagnostics.csv"])
def test_an_optional_file_as_a_fifo_is_left_out_not_waited_on(run, tmp_path, capsys, name):
    replace_with_fifo(run / name)
    with no_hang():
        assert cli_main(report(run, tmp_path)) == 0


def test_a_status_that_is_a_character_device_is_refused(run, tmp_path, capsys) -> None:
    (run / "status").unlink()
    try:
        os.mknod(run / "status", stat.S_IFCHR | 0o644, os.makedev(1, 5))  # /dev/zero
    except PermissionError:
        pytest.skip("creating a device node needs privileges here")
    err = error_of(capsys, report(run, tmp_path))
    assert "status" in err and "not a regular file" in err


def test_a_status_linked_to_a_device_is_refused(run, tmp_path, capsys) -> None:
    (run / "status").unlink()
    (run / "status").symlink_to("/dev/zero")
    err = error_of(capsys, report(run, tmp_path))
    assert "status" in err and "symbolic link" in err


def test_resume_on_a_fifo_status_is_an_error_not_a_hang(run, tmp_path, capsys) -> None:
    replace_with_fifo(run / "status")
    err = error_of(capsys, ["resume", str(run)])
    assert "status" in err and "not a regular file" in err


def test_small_files_are_read_with_a_size_cap(tmp_path) -> None:
    big = tmp_path / "config.json"
    big.write_bytes(b" " * 1000 + b"{}")
    with pytest.raises(UnreadableFile, match=r"config.json: 1002 bytes, more than the 100"):
        read_bytes(big, limit=100)
    assert read_json(big) == {}


def nested(depth: int) -> str:
    return "[" * depth + "]" * depth


@pytest.mark.parametrize("name", ["config.json", "designs.jsonl"])
def test_json_nested_100k_deep_is_one_error_line(run, tmp_path, capsys, name) -> None:
    (run / name).write_text(nested(100_000) + "\n")
    err = error_of(capsys, report(run, tmp_path))
    assert name in err and "nested too deeply" in err


def test_resume_on_a_config_nested_100k_deep_is_one_error_line(run, capsys) -> None:
    RunDir(run).set_status("running")
    (run / "config.json").write_text(nested(100_000))
    err = error_of(capsys, ["resume", str(run)])
    assert "config.json" in err and "nested too deeply" in err
