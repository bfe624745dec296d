"""What the docs promise of the commands themselves: `cosil --version` answers without the
training stack, and `cosil train ROBOT --help` shows each field's default for that choice."""

from __future__ import annotations

import re
import subprocess
import sys

import cosil
from cosil.cli import main
from cosil.cli.config_file import resolve_config


def test_version_imports_no_training_stack():
    script = (
        "import sys\n"
        "from cosil.cli import main\n"
        "code = main(['--version'])\n"
        "print(sorted(m for m in ('jax', 'flax', 'optax', 'cosil.coadapt', 'cosil.cli.train')"
        " if m in sys.modules), code)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [f"cosil {cosil.__version__}", "[] 0"]


def help_text(argv: list[str], capsys) -> str:
    try:
        main(argv)
    except SystemExit as exc:
        assert exc.code == 0
    return re.sub(r"\s+", " ", capsys.readouterr().out)


def test_train_help_shows_the_defaults_of_the_chosen_robot_and_preset(capsys):
    for robot, preset in (("walker", "quick"), ("halfcheetah", "smoke")):
        text = help_text(["train", robot, "--preset", preset, "--help"], capsys)
        config = resolve_config(None, {"robot": robot, "preset": preset}, {}).to_dict()
        assert f"defaults: {robot}, method cosil, preset {preset}" in text
        for field in ("designs", "episodes_per_design", "omega", "lr", "pso_particles"):
            flag = "--" + field.replace("_", "-")
            shown = re.search(re.escape(flag) + r" [A-Z|]+ .*?\(default ([^)]*)\)", text)
            assert shown and shown.group(1) == str(config[field]), (robot, preset, field)


def test_train_help_without_a_robot_says_where_defaults_come_from(capsys):
    text = help_text(["train", "--help"], capsys)
    assert "(default " not in text.split("config fields", 1)[1].split("--reward-scale", 1)[0]
    assert "--help` shows each field's value for that choice" in text
    assert "--print-config" in text
