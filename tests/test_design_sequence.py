"""Replayed designs (``design_sequence`` / ``cosil train --design-sequence FILE``): a run
trains exactly another run's designs after its own bootstrap, and bad sequences are refused
before any work."""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from cosil.cli import main
from cosil.coadapt.loop import CoDesignRun, Hooks
from cosil.coadapt.presets import make_config
from cosil.runs.cache import cached_expert
from cosil.runs.replay import read_design_sequence

WALKER_DESIGNS = ([0.3, 0.6, 0.5, 0.25], [0.5, 0.8, 0.9, 0.3], [0.7, 0.4, 0.3, 0.1])


def write_designs(path, records) -> None:
    path.write_text("".join(json.dumps(r) + "\n" for r in records))


def records(designs=WALKER_DESIGNS, bootstrap=([0.4, 0.45, 0.5, 0.2],)):
    out = [{"design_id": i, "phase": "bootstrap", "design": d} for i, d in enumerate(bootstrap)]
    n = len(out)
    out += [{"design_id": n + i, "phase": "optimised", "design": d} for i, d in enumerate(designs)]
    return out


def test_reads_the_designs_after_the_bootstrap_in_order(tmp_path):
    write_designs(tmp_path / "designs.jsonl", records())
    assert read_design_sequence(tmp_path / "designs.jsonl") == tuple(map(tuple, WALKER_DESIGNS))


@pytest.mark.parametrize(
    "line, message",
    [
        ('{"phase": "optimised", "design": [0.1, "x"]}', "finite numbers"),
        ('{"phase": "optimised", "design": [1e999]}', "finite numbers"),
        ('{"phase": "optimised", "design": [' + "9" * 400 + "]}", "finite numbers"),
        ('{"phase": "optimised"}', "'design' list"),
        ("[" * 100_000 + "]" * 100_000, "not a JSON record"),
        ('{"phase": "optimised", "design": [0.1', "not a JSON record"),  # torn last line
    ],
)
def test_a_bad_record_is_refused_naming_file_and_line(tmp_path, line, message):
    path = tmp_path / "designs.jsonl"
    path.write_text(json.dumps(records()[0]) + "\n" + line + "\n")
    with pytest.raises(ValueError, match=rf"designs.jsonl, line 2: .*{message}"):
        read_design_sequence(path)


def test_links_fifos_and_bootstrap_only_files_are_refused(tmp_path):
    target = tmp_path / "real.jsonl"
    write_designs(target, records())
    (tmp_path / "link.jsonl").symlink_to(target)
    with pytest.raises(ValueError, match="link"):
        read_design_sequence(tmp_path / "link.jsonl")
    os.mkfifo(tmp_path / "fifo.jsonl")
    with pytest.raises(ValueError, match="not a regular file"):
        read_design_sequence(tmp_path / "fifo.jsonl")  # and does not hang
    with pytest.raises(ValueError, match=r"^--design-sequence \S+missing.jsonl: no such file$"):
        read_design_sequence(tmp_path / "missing.jsonl")  # a sentence, not an Errno
    write_designs(tmp_path / "boot.jsonl", records(designs=()))
    with pytest.raises(ValueError, match="no design after the bootstrap"):
        read_design_sequence(tmp_path / "boot.jsonl")


@pytest.mark.parametrize(
    "sequence, message",
    [
        # fewer than designs (2): the count, not the numbers
        (WALKER_DESIGNS[:1], "design_sequence holds 1 design; designs = 2 needs 2 (set designs"),
        ([[0.3, 0.6, 0.5]] * 2, "design_sequence[0] = [0.3, 0.6, 0.5] is not allowed; it must"),
        ([[0.3, 0.6, 0.5, 0.2], [0.3, 0.6, 0.5, 9.0]], "design_sequence[1] = [0.3, 0.6, 0.5, 9.0]"),
    ],
)
def test_a_bad_sequence_is_refused_before_any_work(sequence, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}") as error:
        make_config("walker", "cosil", "smoke", design_sequence=sequence)
    assert "((" not in str(error.value)  # one design named, not the whole sequence
    if "is not allowed" in message:  # the bounds as written: 0.08, not 0.08000000000000002
        assert "from [0.08, 0.09, 0.1, 0.04] to [0.8, 0.9, 1, 0.4] for walker" in str(error.value)


GOOD = [0.3, 0.6, 0.5, 0.2]


@pytest.mark.parametrize(
    "sequence, message",
    [
        (
            [GOOD] * 5 + [[0.3, 0.6, 0.5, 0.5]] + [GOOD] * 2,
            "design_sequence[5] = [0.3, 0.6, 0.5, 0.5]",
        ),
        ([GOOD] * 3 + [[0.3, math.nan, 0.5, 0.2]], "design_sequence[3] = [0.3, nan, 0.5, 0.2]"),
        ([GOOD, [0.3, 0.6, -math.inf, 0.2]], "design_sequence[1] = [0.3, 0.6, -inf, 0.2]"),
        ([GOOD, [0.3, 0.6, 0.5, 10**400]], "design_sequence[1] = [0.3, 0.6, 0.5, 1000"),
        ([GOOD, GOOD, [0.079, 0.6, 0.5, 0.2]], "design_sequence[2] = [0.079, 0.6, 0.5, 0.2]"),
        ([GOOD, [0.3, 0.6, 0.5]], "design_sequence[1] = [0.3, 0.6, 0.5] is not allowed"),
    ],
)
def test_the_first_bad_design_of_many_is_named(sequence, message):
    """Every design the run would train is checked (as one array), the first bad one named."""
    with pytest.raises(ValueError, match=f"^{re.escape(message)}"):
        make_config("walker", "cosil", "smoke", design_sequence=sequence, designs=len(sequence))
    # on the box's edges (its float32 bounds, as the design space holds them) a design is inside
    space = gym.make("cosil/Walker-v0").unwrapped.design_space
    edges = [space.low.tolist(), space.high.tolist(), [*space.low[:2], *space.high[2:]]]
    make_config("walker", "cosil", "smoke", design_sequence=edges, designs=3)


def test_random_designs_cannot_be_interleaved_with_a_sequence():
    with pytest.raises(ValueError, match="^alternate_random"):
        make_config(
            "walker", "coadapt", "smoke", design_sequence=WALKER_DESIGNS, alternate_random=True
        )


def test_a_run_trains_the_replayed_designs_after_its_own_bootstrap(tmp_path):
    config = make_config(
        "walker", "cosil", "smoke", cache_dir=str(tmp_path), design_sequence=WALKER_DESIGNS
    )
    plain = config.replace(design_sequence=())

    def designs_of(cfg):
        hooks = Hooks(log=lambda _m: None, expert=lambda: cached_expert(cfg, lambda _m: None))
        return CoDesignRun(cfg, hooks).run()

    replayed, chosen = designs_of(config), designs_of(plain)
    n_boot = config.schedule.bootstrap_designs
    assert [d.phase for d in replayed] == ["bootstrap"] * n_boot + ["replayed"] * 2
    for record, design in zip(replayed[n_boot:], WALKER_DESIGNS, strict=False):
        np.testing.assert_array_equal(record.design, design)
        assert record.optimiser == {"name": "sequence", "index": record.design_id - n_boot}
    # the bootstrap is the method's own, the same as without a sequence (bit for bit)
    for a, b in zip(replayed[:n_boot], chosen[:n_boot], strict=True):
        assert a.design == b.design and a.env_returns == b.env_returns


def test_cli_records_the_sequence_in_config_json(tmp_path):
    source = tmp_path / "designs.jsonl"
    write_designs(source, records())
    out = tmp_path / "run"
    argv = ["train", "walker", "--preset", "smoke", "--designs", "1"]
    argv += ["--design-sequence", str(source), "--out", str(out)]
    assert main([*argv, "--cache-dir", str(tmp_path / "cache")]) == 0  # in this process
    config = json.loads((out / "config.json").read_text())
    assert config["design_sequence"] == [list(d) for d in WALKER_DESIGNS]
    replayed = [json.loads(line) for line in (out / "designs.jsonl").read_text().splitlines()]
    assert replayed[-1]["phase"] == "replayed" and replayed[-1]["design"] == WALKER_DESIGNS[0]


def replay_printed(capsys, tmp_path, *argv: str, designs: int = 5) -> tuple[int, dict, str]:
    """``cosil train ... --design-sequence FILE --print-config`` of a FILE holding ``designs``
    designs after a bootstrap of two: exit code, printed config, stderr."""
    many = [[0.3 + 0.05 * i, 0.6, 0.5, 0.25] for i in range(designs)]
    write_designs(tmp_path / "designs.jsonl", records(many, bootstrap=WALKER_DESIGNS[:2]))
    flags = ("--design-sequence", str(tmp_path / "designs.jsonl"), "--print-config")
    code = main(["train", *argv, *flags])
    out, err = capsys.readouterr()
    return code, json.loads(out) if code == 0 else {}, err


def test_designs_defaults_to_the_number_the_sequence_holds(tmp_path, capsys):
    code, config, err = replay_printed(capsys, tmp_path, "walker")  # paper: designs 50
    assert code == 0 and config["designs"] == 5 and len(config["design_sequence"]) == 5
    assert "designs = 5: the designs" in err and "designs.jsonl holds after the bootstrap" in err
    code, config, err = replay_printed(capsys, tmp_path, "walker", "--designs", "3")
    assert code == 0 and config["designs"] == 3 and err == ""  # a flag is not overridden
    # a file that sets designs keeps it: here the sequence is long enough
    file = tmp_path / "c.json"
    file.write_text(json.dumps({"robot": "walker", "designs": 4}))
    code, config, err = replay_printed(capsys, tmp_path, "--config", str(file))
    assert code == 0 and config["designs"] == 4 and err == ""


def test_the_readme_replay_of_a_real_run_resolves(capsys):
    """docs/using.md: cosil train walker --method cosil --design-sequence RUN/designs.jsonl, on
    a run of the Walker study (5 optimised designs; the paper's designs is 50)."""
    run = Path(__file__).parents[1] / "docs/results/walker-cosil-coadapt/runs/main"
    source = str(run / "walker-coadapt-seed0" / "designs.jsonl")
    argv = ["train", "walker", "--method", "cosil", "--design-sequence", source]
    assert main([*argv, "--print-config"]) == 0
    config = json.loads(capsys.readouterr().out)
    assert config["designs"] == 5 == len(config["design_sequence"])
    assert config["design_sequence"] == [list(d) for d in read_design_sequence(source)]


@pytest.mark.parametrize(
    "argv",
    [
        ("walker", "--designs", "50"),
        ("walker", "--preset", "quick", "--designs", "6"),
    ],
)
def test_too_many_designs_for_the_sequence_is_one_short_error(tmp_path, capsys, argv):
    code, _, err = replay_printed(capsys, tmp_path, *argv)
    want = int(argv[-1])
    assert code == 2 and err.count("\n") == 1
    assert err == (
        f"cosil: error: --design-sequence {tmp_path / 'designs.jsonl'} holds 5 designs after the "
        f"bootstrap; designs = {want} needs {want} (pass --designs 5 or fewer)\n"
    )


def test_a_config_file_whose_designs_exceed_the_sequence_is_refused(tmp_path, capsys):
    file = tmp_path / "c.json"
    file.write_text(json.dumps(make_config("walker", "coadapt").to_dict()))  # designs 50
    code, _, err = replay_printed(capsys, tmp_path, "--config", str(file), "--method", "cosil")
    assert code == 2 and "holds 5 designs after the bootstrap; designs = 50 needs 50" in err
    assert sorted(os.listdir(tmp_path)) == ["c.json", "designs.jsonl"]  # nothing started


def test_a_sequence_of_another_robot_is_named_with_its_file(tmp_path, capsys):
    code, _, err = replay_printed(capsys, tmp_path, "halfcheetah", "--designs", "2")
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"cosil: error: --design-sequence {tmp_path / 'designs.jsonl'}: ")
    assert "design_sequence[0] = [0.3, 0.6, 0.5, 0.25] is not allowed; it must be 6" in err
