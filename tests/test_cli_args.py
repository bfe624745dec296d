"""Arguments of the small commands: numbers checked before any work, names from the known
set, and the files they write never written through a link."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from cosil.cli import build_parser
from cosil.cli import main as cli_main


def exit_code(argv: list[str]) -> int:
    try:
        return cli_main(argv)
    except SystemExit as exc:  # argparse's own usage error
        return int(exc.code)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["demo", "walker", "--designs", "0"], "argument --designs: '0' is not allowed"),
        (["demo", "walker", "--designs", "-1"], "argument --designs: '-1' is not allowed"),
        (["demo", "walker", "--steps", "-5"], "argument --steps: '-5' is not allowed"),
        (["demo", "walker", "--seed", "x"], "argument --seed: 'x' is not allowed"),
        (["report", ".", "--paired-reference", "cosl"], "'cosl' is no method"),
        (["train", "walker", "--grad-clip-norm", "nonee"], "'nonee'; allowed: a float or none"),
    ],
)
def test_bad_numbers_and_names_are_refused_before_any_work(
    argv, expected, tmp_path, capsys, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert exit_code(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # no output folder made


def test_demo_writes_its_picture_and_summary(tmp_path) -> None:
    out = tmp_path / "demo"
    assert cli_main(["demo", "walker", "--designs", "2", "--steps", "5", "--out", str(out)]) == 0
    summary = json.loads((out / "demo.json").read_text())
    assert summary["robot"] == "walker" and len(summary["designs"]) == 2
    assert all(d["steps"] <= 5 for d in summary["designs"])
    random_design = summary["designs"][1]["design"]  # exact, so it can be rendered again
    assert any(round(v, 4) != v for v in random_design)
    assert (out / "designs.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_one_design_is_one_design_not_one_designs(tmp_path, capsys) -> None:
    argv = ["demo", "walker", "--designs", "1", "--steps", "5", "--out", str(tmp_path)]
    assert cli_main(argv) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith("1 design in ")


def test_render_and_demo_replace_a_planted_link_and_leave_its_target_alone(tmp_path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    png = tmp_path / "out.png"
    png.symlink_to(victim)
    argv = ["render", "walker", "--width", "32", "--height", "32", "--out", str(png)]
    assert cli_main(argv) == 0
    out = tmp_path / "demo"
    out.mkdir()
    (out / "demo.json").symlink_to(victim)
    assert cli_main(["demo", "walker", "--designs", "1", "--steps", "1", "--out", str(out)]) == 0
    assert victim.read_text() == "keep"
    assert not png.is_symlink() and png.read_bytes()[:4] == b"\x89PNG"
    assert not (out / "demo.json").is_symlink()


def test_sweep_help_gives_the_sweep_defaults(capsys) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["sweep", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default OUT/.cache)" in text
    assert "a local Ray instance" not in text.replace("never starts a Ray instance", "")


def test_top_level_help_describes_the_tool_not_the_module(capsys) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--help"])
    text = capsys.readouterr().out
    assert "add_parser" not in text and "self-imitation" in text


def test_render_accepts_a_design_and_names_it_in_help(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["render", "--help"])
    assert "design parameters" in capsys.readouterr().out
    out = Path(tmp_path) / "w.png"
    argv = ["render", "walker", "--design", "0.5", "0.5", "0.5", "0.2"]
    assert cli_main([*argv, "--width", "32", "--height", "32", "--out", str(out)]) == 0
    from cosil.envs.render import png_bytes, render_design

    design = [0.5, 0.5, 0.5, 0.2]  # the picture is that design's, not the stock one
    assert out.read_bytes() == png_bytes(render_design("walker", design, width=32, height=32))
    assert out.read_bytes() != png_bytes(render_design("walker", None, width=32, height=32))


@pytest.mark.parametrize(
    ("preset", "expected"),
    [("paper", "walker-coil-seed3"), ("quick", "walker-coil-quick-seed3")],
)
def test_the_default_run_folder_names_a_smaller_preset(preset, expected, monkeypatch) -> None:
    import cosil.runs.lifecycle

    seen = []

    def train(config, out):  # records where the run would go, trains nothing
        seen.append(out)
        return SimpleNamespace(run_dir=SimpleNamespace(status="completed", path=out), stop=None)

    monkeypatch.setattr(cosil.runs.lifecycle, "train", train)
    assert cli_main(["train", "walker", "--method", "coil", "--seed", "3", "--preset", preset]) == 0
    assert seen == [str(Path("runs") / expected)]


@pytest.mark.parametrize(("name", "code"), [("SIGTERM", 143), ("SIGINT", 130), (None, 1)])
def test_a_stopped_sweep_exits_128_plus_its_signal_as_train_does(
    name, code, tmp_path, monkeypatch
) -> None:
    import cosil.cli.sweep as sweep_cli
    from cosil.sweep.scheduler import SweepResult

    monkeypatch.setattr(sweep_cli, "run_sweep", lambda spec, dry_run: SweepResult([], True, name))
    argv = ["sweep", "--robots", "walker", "--methods", "cosil", "--out", str(tmp_path / "s")]
    assert cli_main(argv) == code


@pytest.mark.parametrize(
    "argv",
    [["sweep", "--robots", "walker"], ["report", ".", "--tile", "0"], ["video"], ["train", "x"]],
)
def test_a_usage_error_is_two_lines_not_every_flag(argv, capsys) -> None:
    assert exit_code(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"usage: cosil {argv[0]} ") and err.count("\n") == 2, err


def test_resume_flags_are_checked_as_flags(tmp_path, capsys) -> None:
    assert exit_code(["resume", str(tmp_path), "--designs", "-1"]) == 2
    assert "argument --designs: '-1' is not allowed; an integer >= 0" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert exit_code(["resume", str(tmp_path), "--cache-dir", str(blocker)]) == 2
    err = capsys.readouterr().err  # refused before the run directory is looked at
    assert f"--cache-dir {blocker} is not allowed: it is not a directory" in err
