"""What a researcher adding a robot of their own gets wrong, named at once: a stock design that
does not reproduce the model, a design box that does not hold it (or ignores design_bounds), a
misspelt marker site, and a ``--robot-module`` the command line cannot use."""

from __future__ import annotations

import os
import sys

import hopper_robot
import numpy as np
import pytest
from folders import made

import cosil.envs
from cosil.cli import main
from cosil.envs import Marker
from cosil.envs.go1 import Go1Env
from cosil.envs.halfcheetah import HalfCheetahEnv
from cosil.envs.humanoid import HumanoidEnv
from cosil.envs.walker import WalkerEnv


class LongLegHopper(hopper_robot.HopperEnv):
    stock_design = (0.45, 0.6)  # the XML's leg is 0.5


class ThreeNameHopper(hopper_robot.HopperEnv):
    design_names = ("thigh", "leg", "foot")


class AbsoluteHopper(hopper_robot.HopperEnv):
    def _design_box(self, stock, low, high):
        return np.array([0.2, 0.2]), np.array([0.8, 0.8])


class OutsideHopper(hopper_robot.HopperEnv):
    def _design_box(self, stock, low, high):
        return np.array([0.1, 0.6]), np.array([0.8, 0.8])  # the leg's 0.5 is below 0.6


class SwappedHopper(hopper_robot.HopperEnv):
    def _design_box(self, stock, low, high):
        return np.array([0.2, 0.8]), np.array([0.8, 0.2])


class SwappedBoxHopper(hopper_robot.HopperEnv):
    def _design_box(self, stock, low, high):
        from gymnasium import spaces

        return spaces.Box(np.array([0.2, 0.8]), np.array([0.8, 0.2]), dtype=np.float64)


class CappedHopper(hopper_robot.HopperEnv):
    """Multiples of the stock design within an absolute cap: design_bounds are not ignored."""

    def _design_box(self, stock, low, high):
        return np.maximum(low * stock, 0.1), np.minimum(high * stock, 0.8)


class TypoMarkerHopper(hopper_robot.HopperEnv):
    def _markers(self):
        return [Marker("foot", "tooe", "hip", "leg")]


class SiteKeyHopper(hopper_robot.HopperEnv):
    """A geometry key may name a site: the foot marker moves with the leg's length."""

    def _geometry(self, design):
        site = np.array([-0.065, 0, 0.2 * design[1]])  # 0.1 at the stock leg, 0.5
        return {**super()._geometry(design), ("site", "foot", "pos"): site}


@pytest.mark.parametrize(
    "cls", [HalfCheetahEnv, WalkerEnv, HumanoidEnv, Go1Env, hopper_robot.HopperEnv]
)
def test_every_built_in_robot_reproduces_its_model_at_its_stock_design(cls) -> None:
    env = cls()  # the check runs at construction (Walker and Hopper agree to 1e-16)
    assert np.array_equal(env.design, np.asarray(cls.stock_design))


def test_a_stock_design_that_is_not_the_models_is_named() -> None:
    with pytest.raises(ValueError) as err:
        LongLegHopper()
    text = str(err.value)
    assert text.startswith("LongLegHopper: _geometry(stock_design) gives ('body', 'leg', 'pos')")
    assert "= [0, 0, -0.75], the model has [0, 0, -0.7]" in text
    assert "stock_design must reproduce the model" in text


def test_a_stock_design_of_the_wrong_length_is_named() -> None:
    with pytest.raises(ValueError, match=r"ThreeNameHopper: stock_design = \(0.45, 0.5\) has 2 "):
        ThreeNameHopper()


def test_a_stock_design_outside_its_own_box_is_named() -> None:
    with pytest.raises(ValueError, match=r"OutsideHopper: stock_design\[1\] \(leg\) = 0.5 is "):
        OutsideHopper()


def test_a_box_with_low_above_high_names_the_robot_and_the_parameter() -> None:
    with pytest.raises(ValueError, match=r"SwappedHopper: the design box of leg \(design\[1\]\)"):
        SwappedHopper()
    with pytest.raises(ValueError, match=r"SwappedBoxHopper._design_box: Box all low values"):
        SwappedBoxHopper()


def test_design_bounds_an_absolute_box_ignores_are_refused() -> None:
    assert AbsoluteHopper().design_space.low.tolist() == [0.2, 0.2]
    with pytest.raises(ValueError) as err:
        AbsoluteHopper(design_bounds=(0.5, 1.5))
    assert "hopper: design_bounds=(0.5, 1.5) is not allowed: AbsoluteHopper._design_box" in str(
        err.value
    )
    assert "leave design_bounds at (0.2, 2.0)" in str(err.value)
    # a box that uses them takes them
    box = CappedHopper(design_bounds=(0.5, 1.5)).design_space
    assert np.allclose(box.low, [0.225, 0.25]) and np.allclose(box.high, [0.675, 0.75])
    assert CappedHopper().design_space.high.tolist() == [0.8, 0.8]


def test_a_misspelt_marker_site_is_named_with_the_sites_there_are() -> None:
    with pytest.raises(ValueError) as err:
        TypoMarkerHopper()
    text = str(err.value)
    assert text.startswith("TypoMarkerHopper._markers: Marker(kind='foot', site='tooe'")
    assert "site = 'tooe', which names no site" in text and "'foot', 'hip'" in text


def test_a_geometry_key_may_name_a_site() -> None:
    env = SiteKeyHopper()
    env.set_design([0.45, 0.7])
    assert np.allclose(env.model.site("foot").pos, [-0.065, 0, 0.14])


# ------------------------------------------------------------------------ --robot-module
@pytest.fixture
def cli(tmp_path, monkeypatch, capsys):
    """``main(argv)`` in ``tmp_path`` as the ``cosil`` console script runs it: the working
    folder not on Python's path. Returns (exit code, stderr)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    monkeypatch.setenv(cosil.envs.ROBOT_MODULES_ENV, "")
    monkeypatch.setattr(cosil.envs, "ROBOTS", dict(cosil.envs.ROBOTS))

    def run(*argv: str) -> tuple[int, str]:
        code = main(list(argv))
        return code, capsys.readouterr().err

    return run


def refused(result: tuple[int, str], tmp_path, *files: str) -> str:
    code, err = result
    assert code == 2 and err.startswith("cosil: error: --robot-module") and "Traceback" not in err
    assert made(tmp_path) == sorted(files)  # no directory made
    return err


def test_a_path_without_py_says_to_name_the_file(cli, tmp_path) -> None:
    (tmp_path / "footy_a.py").write_text("")
    err = refused(cli("--robot-module", "./footy_a", "train", "footy"), tmp_path, "footy_a.py")
    assert "./footy_a is neither a .py file nor a module name" in err
    assert "name the .py file (--robot-module ./footy_a.py)" in err


def test_a_module_name_of_a_file_off_the_path_suggests_the_file(cli, tmp_path) -> None:
    (tmp_path / "footy_b.py").write_text("")
    err = refused(cli("--robot-module", "footy_b", "train", "footy"), tmp_path, "footy_b.py")
    assert "No module named 'footy_b'" in err
    assert "footy_b.py is in the working folder, which is not on Python's path" in err
    assert "--robot-module ./footy_b.py" in err


def test_the_flag_after_the_command_says_it_goes_before(cli, tmp_path) -> None:
    err = refused(cli("train", "footy", "--robot-module", "footy.py", "--seed", "1"), tmp_path)
    assert "--robot-module footy.py comes after the command 'train'" in err
    assert "cosil --robot-module footy.py train footy --seed 1" in err


def test_a_module_that_registers_no_robot_is_named(cli, tmp_path) -> None:
    (tmp_path / "footy_c.py").write_text("X = 1\n")
    err = refused(cli("--robot-module", "footy_c.py", "train", "footy"), tmp_path, "footy_c.py")
    assert "--robot-module footy_c.py: the module registered no robot" in err
    assert "register_robot(" in err and "'walker'" in err


def test_an_entry_point_named_after_the_file_is_refused(cli, tmp_path) -> None:
    (tmp_path / "footy_d.py").write_text(
        "from cosil.envs import register_robot\n"
        "register_robot('footy_d', 'cosil/FootyD-v0', 'footy_d:FootyEnv', 100)\n"
    )
    err = refused(cli("--robot-module", "footy_d.py", "train", "footy_d"), tmp_path, "footy_d.py")
    assert "robot 'footy_d' has entry point 'footy_d:FootyEnv'" in err
    assert 'f"{__name__}:CLASS"' in err and "cosil_robot_STEM" in err


def test_a_module_that_registers_a_robot_is_taken(cli, tmp_path) -> None:
    (tmp_path / "footy_e.py").write_text(
        "from cosil.envs import register_robot\n"
        "register_robot('footy_e', 'cosil/FootyE-v0', f'{__name__}:FootyEnv', 100)\n"
    )
    cosil.envs.import_robot_modules(["footy_e.py"])
    assert cosil.envs.ROBOTS["footy_e"].entry_point == "cosil_robot_footy_e:FootyEnv"
    assert os.environ[cosil.envs.ROBOT_MODULES_ENV] == str(tmp_path / "footy_e.py")
