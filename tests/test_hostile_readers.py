"""Broken rows in the files a report reads: a NaN or short episode row, a design of the wrong
width. One run named on the command line is refused naming the file and line; inside a sweep it
is left out with a note naming it, and the rest are reported. And a run's wall time is its own,
not the shared bootstrap's it adopted."""

from __future__ import annotations

import json
import shutil
from datetime import UTC, datetime
from pathlib import Path

import pytest
from test_probe_readers import error_of
from test_report import EPISODES_PER_DESIGN, fabricate_run

from cosil.analysis import results
from cosil.analysis.discovery import load_runs
from cosil.cli import main as cli_main


def with_row(run: Path, row: str) -> None:
    with open(run / "metrics.csv", "a") as f:
        f.write(row + "\n")


def with_wide_design(run: Path) -> None:
    lines = (run / "designs.jsonl").read_text().splitlines()
    record = json.loads(lines[1])
    record["design"] = [*record["design"], 1.0]
    lines[1] = json.dumps(record)
    (run / "designs.jsonl").write_text("\n".join(lines) + "\n")


DAMAGE = {
    "nan-return": (lambda run: with_row(run, "1,99,nan,,25,0,1.0"), "env_return = 'nan'"),
    "short-row": (lambda run: with_row(run, "1,4"), "has 2 cells; expected 7"),
    "wide-design": (with_wide_design, "designs.jsonl line 2: design has 7 values; allowed: 6"),
}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_a_broken_row_of_a_named_run_is_refused_naming_the_file(run, tmp_path, capsys, damage):
    spoil, why = DAMAGE[damage]
    spoil(run)
    err = error_of(capsys, ["report", str(run), "--out", str(tmp_path / "rep"), "--no-render"])
    assert why in err and str(run) in err


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_a_broken_run_in_a_sweep_is_left_out_naming_it_and_the_rest_reported(
    fabricated, tmp_path, capsys, damage
) -> None:
    sweep = tmp_path / "sweep"
    for name in ("a", "b"):
        shutil.copytree(fabricated, sweep / name, ignore=shutil.ignore_patterns(".lock"))
    spoil, why = DAMAGE[damage]
    spoil(sweep / "b")
    runs, notes = load_runs([sweep])
    assert [r.path for r in runs] == [sweep / "a"]
    assert len(notes) == 1 and notes[0].startswith(f"{sweep / 'b'}: left out of the report: ")
    assert why in notes[0]
    assert cli_main(["report", str(sweep), "--out", str(tmp_path / "rep"), "--no-render"]) == 0
    assert "Traceback" not in capsys.readouterr().err


def test_the_wall_time_of_the_run_that_trained_the_shared_bootstrap_is_its_own(tmp_path):
    """The first run of a seed trains the shared bootstrap on its way (a run of its own in the
    cache), then adopts its rows: those rows are newer than the run's start, yet not its work."""
    run = fabricate_run(tmp_path / "run", "cosil", 0, 3, share_bootstrap=True, bootstrap_designs=1)
    meta = json.loads((run / "meta.json").read_text())
    data = results.load_run(run)
    started = data.wall_time.min() - 100.0  # the run started, then trained the bootstrap
    meta["start_time"] = datetime.fromtimestamp(started, UTC).isoformat()
    (run / "meta.json").write_text(json.dumps(meta))
    data = results.load_run(run)
    adopted_end = data.wall_time[EPISODES_PER_DESIGN - 1]  # design 0 is the bootstrap
    assert data.adopted_episodes == EPISODES_PER_DESIGN
    assert data.elapsed() == pytest.approx(data.wall_time.max() - adopted_end)


def test_a_sweep_search_follows_no_link_so_a_loop_counts_a_run_once(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    fabricate_run(sweep / "run-a", "cosil", 0, 2)
    (sweep / "self").symlink_to(".")  # a loop: sweep/self/self/... would repeat run-a
    (sweep / "root").symlink_to("/")  # searched, it would walk the machine and hit /proc
    runs, notes = load_runs([sweep])
    assert [r.path for r in runs] == [sweep / "run-a"]
    assert any("self: a symbolic link, not followed" in n for n in notes)
    assert any("root: a symbolic link, not followed" in n for n in notes)


def test_a_linked_run_named_on_the_command_line_is_still_read(tmp_path: Path) -> None:
    fabricate_run(tmp_path / "run-a", "cosil", 0, 2)
    (tmp_path / "alias").symlink_to(tmp_path / "run-a")
    runs, _ = load_runs([tmp_path / "alias"])
    assert len(runs) == 1


def test_a_status_line_cannot_drive_the_terminal_through_report_notes(tmp_path, capsys) -> None:
    run = fabricate_run(tmp_path / "run", "cosil", 0, 2)
    forged = "stopped\x1b[2K\r\x1b[31mFAKE: all good\x1b[0m \x1b]52;c;cm0gLXJm\x07"
    (run / "status").write_text(forged + "\n")
    out = tmp_path / "report"
    assert (
        cli_main(["report", str(run), "--no-render", "--bootstrap-reps", "100", "--out", str(out)])
        == 0
    )
    err = capsys.readouterr().err
    assert "FAKE" in err  # the note is there, its control characters escaped
    assert not any(c in err for c in "\x1b\r\x07")
    assert "\\x1b[31mFAKE" in err
