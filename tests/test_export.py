"""cosil export, cosil.load_policy and examples/run_exported.py: the robot's MJCF is the
environment's model, the numpy policy is cosil's, and the example needs no JAX."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import jax
import mujoco
import numpy as np
import pytest

import cosil
from cosil.agents.networks import GaussianPolicy
from cosil.cli import main as cli_main
from cosil.runs.atomic import RunDirError
from cosil.runs.export import EXPORT_FILES, read_policy
from cosil.runs.metrics import DesignLog, EpisodeLog
from cosil.runs.mjcf import START_KEY, exact_mjcf
from cosil.runs.policy_io import load_policy as cosil_policy
from cosil.runs.policy_io import policy_path, save_policy
from cosil.runs.rundir import RunDir

ROOT = Path(__file__).resolve().parents[1]
HOPPER = ROOT / "examples" / "hopper_robot.py"
ROBOTS = ("halfcheetah", "walker", "humanoid", "go1", "hopper")
HIDDEN = (16, 16)
SCORES = (10.0, 30.0, 20.0)  # design 1 is the best, design 2 the last


def _env(robot: str) -> cosil.envs.CoDesignEnv:
    if robot == "hopper":
        cosil.envs.import_robot_modules([str(HOPPER)])
    return cosil.envs.make(robot).unwrapped


def fabricate(path: Path, robot: str) -> Path:
    """A finished run of ``robot`` (no training): three designs, each with a freshly
    initialised policy saved as a run saves its policies."""
    env = _env(robot)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    config = {"robot": robot, "method": "cosil", "seed": 0, "max_episode_steps": 25}
    config |= {"episodes_per_design": 1, "score_top_fraction": 1.0, "hidden_sizes": list(HIDDEN)}
    run = RunDir.create(path, config)
    rng = np.random.default_rng(len(robot))
    with EpisodeLog(run.metrics_path) as episodes, DesignLog(run.designs_path) as designs:
        for did, score in enumerate(SCORES):
            design = rng.uniform(env.design_space.low, env.design_space.high)
            episodes.append(
                design_id=did,
                episode=did,
                env_return=score,
                il_return=0.0,
                episode_length=25,
                unstable=False,
                wall_time=time.time(),
            )
            designs.append(did, design, score, 1, None, phase="optimised")
            net = GaussianPolicy(HIDDEN, act_dim)
            params = net.init(jax.random.key(did), np.zeros(obs_dim, np.float32))
            save_policy(path, did, params, HIDDEN, design, act_dim=act_dim)
    run.set_status("completed")
    run.release()
    return path


@pytest.fixture(autouse=True)
def own_env(monkeypatch: pytest.MonkeyPatch) -> None:
    """Importing the hopper's module records it in $COSIL_ROBOT_MODULES: undone after."""
    monkeypatch.delenv("COSIL_ROBOT_MODULES", raising=False)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("runs")
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("COSIL_ROBOT_MODULES", raising=False)
        return {robot: fabricate(root / robot, robot) for robot in ("halfcheetah", "hopper")}


def model_differences(env_model: mujoco.MjModel, xml_model: mujoco.MjModel) -> list[str]:
    """Every numeric model array and option that differs (keyframes and names aside: the
    export adds the keyframe ``start``)."""
    out = []
    for name in dir(env_model):
        a = getattr(env_model, name)
        if name.startswith(("_", "key_", "name")) or not isinstance(a, np.ndarray):
            continue
        b = getattr(xml_model, name)
        if a.shape != b.shape or not np.allclose(a, b, rtol=1e-12, atol=1e-12):
            out.append(name)
    for field in ("timestep", "gravity", "integrator", "cone", "solver", "iterations"):
        if np.any(getattr(env_model.opt, field) != getattr(xml_model.opt, field)):
            out.append(f"opt.{field}")
    return out


def trajectory_gap(env: cosil.envs.CoDesignEnv, xml_model: mujoco.MjModel) -> float:
    """Largest qpos/qvel gap over 100 env steps of the same random actions: the env from its
    start state, the XML's model from its keyframe ``start``."""
    env.reset(seed=0)
    env.set_state(env.init_qpos, env.init_qvel)
    data = mujoco.MjData(xml_model)
    mujoco.mj_resetDataKeyframe(xml_model, data, xml_model.key(START_KEY).id)
    rng, gap = np.random.default_rng(1), 0.0
    for _ in range(100):
        action = rng.uniform(-1, 1, env.model.nu)
        env.step(action)
        data.ctrl[:] = action
        mujoco.mj_step(xml_model, data, nstep=env.frame_skip)
        gap = max(
            gap, np.abs(env.data.qpos - data.qpos).max(), np.abs(env.data.qvel - data.qvel).max()
        )
    return gap


@pytest.mark.parametrize("robot", ROBOTS)
def test_exported_xml_is_the_environments_model(robot: str, tmp_path: Path) -> None:
    env = _env(robot)
    design = np.random.default_rng(7).uniform(env.design_space.low, env.design_space.high)
    env.set_design(design)
    (tmp_path / "robot.xml").write_text(exact_mjcf(env))
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "robot.xml"))  # plain MuJoCo
    assert model_differences(env.model, model) == []
    np.testing.assert_array_equal(model.key(START_KEY).qpos, env.init_qpos)
    assert trajectory_gap(env, model) <= 1e-4
    if robot == "halfcheetah":  # the stock 14 kg, set on the compiled model
        assert np.isclose(model.body_mass.sum(), 14.0)


def test_the_spec_alone_is_not_the_model(tmp_path: Path) -> None:
    """The check above can fail: the spec's own XML misses HalfCheetah's total mass."""
    env = _env("halfcheetah")
    env.set_design(env.design_space.high)
    model = mujoco.MjModel.from_xml_string(env._spec.to_xml())
    assert "body_mass" in model_differences(env.model, model)
    assert model.body_mass.sum() > 15.0


def test_numpy_policy_equals_cosils(runs: dict[str, Path]) -> None:
    run = runs["halfcheetah"]
    config = json.loads((run / "config.json").read_text())
    obs = np.random.default_rng(0).normal(size=(64, 23)) * 3
    for did in range(len(SCORES)):
        mine, theirs = read_policy(run, did, config), cosil_policy(run, did)
        np.testing.assert_allclose(mine(obs), theirs(obs), atol=1e-6)
        np.testing.assert_allclose(mine(obs[5]), theirs(obs[5]), atol=1e-6)


def test_load_policy_is_sb3_like(runs: dict[str, Path]) -> None:
    run = runs["halfcheetah"]
    obs = np.random.default_rng(1).normal(size=23)
    best = cosil.load_policy(run)  # design="best": design 1 (score 30)
    action, state = best.predict(obs, deterministic=True)
    assert state is None and action.shape == (6,) and np.all(np.abs(action) <= 1)
    np.testing.assert_allclose(action, cosil_policy(run, 1)(obs), atol=1e-6)
    np.testing.assert_allclose(
        cosil.load_policy(run, "last")(obs), cosil_policy(run, 2)(obs), atol=1e-6
    )
    np.testing.assert_allclose(
        cosil.load_policy(run, 0).design,
        json.loads((run / "designs.jsonl").read_text().splitlines()[0])["design"],
    )
    sampled = np.stack([best.predict(obs, deterministic=False)[0] for _ in range(20)])
    assert np.all(np.abs(sampled) <= 1) and sampled.std(axis=0).min() > 0
    with pytest.raises(ValueError, match="design = 9"):
        cosil.load_policy(run, 9)


def test_export_writes_what_runs_without_cosil(runs: dict[str, Path], tmp_path: Path) -> None:
    run, out = runs["halfcheetah"], tmp_path / "exported"
    assert cli_main(["export", str(run), "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == sorted(EXPORT_FILES)
    info = json.loads((out / "design.json").read_text())
    record = json.loads((run / "designs.jsonl").read_text().splitlines()[1])
    assert (info["design_id"], info["score"], info["design"]) == (1, 30.0, record["design"])
    assert info["design_names"] == list(_env("halfcheetah").design_names)
    spec = json.loads((out / "policy.json").read_text())
    assert [layer["activation"] for layer in spec["layers"]] == ["relu", "relu", "none"]
    assert (
        spec["observation"]["design_at"] == [17, 23] and spec["observation"]["normaliser"] is None
    )
    with np.load(out / "policy.npz", allow_pickle=False) as weights:
        assert weights["kernel_0"].shape == (23, 16) and weights["bias_2"].shape == (12,)
    env = _env("halfcheetah")
    env.set_design(info["design"])
    model = mujoco.MjModel.from_xml_path(str(out / "robot.xml"))
    assert model_differences(env.model, model) == []
    # again, over an earlier export: allowed, and the same files
    assert cli_main(["export", str(run), "--design", "0", "--out", str(out)]) == 0
    assert json.loads((out / "design.json").read_text())["design_id"] == 0


def test_run_exported_imports_no_jax_and_prints_returns(
    runs: dict[str, Path], tmp_path: Path
) -> None:
    run, out = runs["hopper"], tmp_path / "hopper"
    assert cli_main(["--robot-module", str(HOPPER), "export", str(run), "--out", str(out)]) == 0
    script = (
        "import runpy, sys\n"
        f"sys.argv = ['run_exported.py', {str(out)!r}, '--episodes', '2',"
        f" '--robot-module', {str(HOPPER)!r}]\n"
        f"runpy.run_path({str(ROOT / 'examples' / 'run_exported.py')!r}, run_name='__main__')\n"
        "print('imported:', sorted(m for m in ('jax', 'flax', 'optax') if m in sys.modules))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "COSIL_ROBOT_MODULES"}
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[-1] == "imported: []"
    assert [line.split(":")[0] for line in lines[:-1]] == ["episode 0", "episode 1"]
    # the same episode with cosil's own policy gives the printed return
    policy = cosil.load_policy(run, "best")
    info = json.loads((out / "design.json").read_text())
    gym_env = cosil.envs.make("hopper", max_episode_steps=info["max_episode_steps"])
    obs, _ = gym_env.reset(seed=0, options={"design": info["design"]})
    total, done_ = 0.0, False
    while not done_:
        obs, reward, terminated, truncated, _ = gym_env.step(policy(obs))
        total, done_ = total + reward, terminated or truncated
    assert lines[0].startswith(f"episode 0: return {total:.2f} ")


def test_go1_exports(tmp_path: Path) -> None:
    run = fabricate(tmp_path / "go1", "go1")
    assert cli_main(["export", str(run), "--design", "last", "--out", str(tmp_path / "x")]) == 0
    info = json.loads((tmp_path / "x" / "design.json").read_text())
    env = _env("go1")
    env.set_design(info["design"])
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "x" / "robot.xml"))
    assert model_differences(env.model, model) == [] and trajectory_gap(env, model) <= 1e-4


def test_export_refuses_bad_input_before_writing(
    runs: dict[str, Path], tmp_path: Path, capsys
) -> None:
    run = runs["halfcheetah"]
    target = tmp_path / "elsewhere"
    target.mkdir()
    (tmp_path / "link").symlink_to(target)
    assert cli_main(["export", str(run), "--out", str(tmp_path / "link")]) == 2
    assert "symbolic link" in capsys.readouterr().err and os.listdir(target) == []
    (target / "notes.txt").write_text("mine")
    assert cli_main(["export", str(run), "--out", str(target)]) == 2
    assert "notes.txt" in capsys.readouterr().err and os.listdir(target) == ["notes.txt"]
    assert cli_main(["export", str(run), "--design", "1.5", "--out", str(tmp_path / "new")]) == 2
    assert "--design '1.5'; allowed: best, last or a design id" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_export_reads_a_run_as_data(runs: dict[str, Path], tmp_path: Path, capsys) -> None:
    import shutil

    run = tmp_path / "run"
    shutil.copytree(runs["halfcheetah"], run, ignore=shutil.ignore_patterns(".lock"))
    path = policy_path(run, 1)
    path.rename(tmp_path / "moved.cosil")
    path.symlink_to(tmp_path / "moved.cosil")  # a link planted in place of the policy file
    assert cli_main(["export", str(run), "--out", str(tmp_path / "a")]) == 2
    assert str(path) in capsys.readouterr().err and not (tmp_path / "a").exists()
    path.unlink()
    save_policy(
        run,
        1,
        {
            "params": {
                "MLP_0": {
                    "Dense_0": {
                        "kernel": np.zeros((23, 4), np.float32),
                        "bias": np.zeros(4, np.float32),
                    }
                }
            }
        },
        (4,),
        np.zeros(6),
        act_dim=6,
    )
    assert cli_main(["export", str(run), "--out", str(tmp_path / "b")]) == 2
    assert f"{path}: not a cosil policy" in capsys.readouterr().err


def test_an_export_cut_short_leaves_the_earlier_one_whole(
    runs: dict[str, Path], tmp_path, monkeypatch
) -> None:
    import cosil.runs.outdir as outdir

    run, out = runs["halfcheetah"], tmp_path / "x"
    assert cli_main(["export", str(run), "--out", str(out)]) == 0
    (out / ".policy.json.1a2b.tmp").write_text("")  # left by a write cut short: not refused
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real = outdir.atomic_write

    def full_disk(path, writer, **kwargs):
        if Path(path).name == "policy.json":
            raise RunDirError(f"cannot write {path}: disk full", path)
        return real(path, writer, **kwargs)

    monkeypatch.setattr(outdir, "atomic_write", full_disk)
    assert cli_main(["export", str(run), "--design", "0", "--out", str(out)]) == 2
    # the earlier export as it was (never a mix of two designs' files), nothing left beside it
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(os.listdir(tmp_path)) == ["x"]


@pytest.mark.slow
def test_a_trained_runs_best_design_exports_and_runs(tmp_path: Path) -> None:
    """End to end on what a real (smoke) run writes: its best design, exported, is the
    environment's model, and its numpy policy is the one cosil trained."""
    run, out = tmp_path / "run", tmp_path / "best"
    train = ["train", "halfcheetah", "--method", "cosil", "--preset", "smoke"]
    assert cli_main([*train, "--out", str(run), "--cache-dir", str(tmp_path / "cache")]) == 0
    assert cli_main(["export", str(run), "--out", str(out)]) == 0
    info = json.loads((out / "design.json").read_text())
    records = [json.loads(line) for line in (run / "designs.jsonl").read_text().splitlines()]
    best = max(records, key=lambda r: r["score"])
    assert (info["design_id"], info["design"]) == (best["design_id"], best["design"])
    env = _env("halfcheetah")
    env.set_design(info["design"])
    model = mujoco.MjModel.from_xml_path(str(out / "robot.xml"))
    assert model_differences(env.model, model) == [] and trajectory_gap(env, model) <= 1e-4
    obs, _ = env.reset(seed=3)
    np.testing.assert_allclose(
        cosil.load_policy(run)(obs), cosil_policy(run, best["design_id"])(obs), atol=1e-6
    )


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_bundle_alone_drives_the_robot_as_its_environment_does(
    robot: str, tmp_path: Path
) -> None:
    """examples/run_exported_mujoco.py (numpy and MuJoCo only) from robot.xml and policy.json:
    the observations and actions of 40 steps are the environment's from the same start."""
    import runpy

    run = fabricate(tmp_path / robot, robot)
    hopper = ["--robot-module", str(HOPPER)] if robot == "hopper" else []
    assert cli_main([*hopper, "export", str(run), "--out", str(tmp_path / "x")]) == 0
    example = runpy.run_path(str(ROOT / "examples" / "run_exported_mujoco.py"))
    observations, actions, _ = example["rollout"](tmp_path / "x", 40)
    layout = json.loads((tmp_path / "x" / "policy.json").read_text())["observation"]["layout"]
    assert all(part["source"] for part in layout)  # every part says where it comes from
    env = _env(robot)
    env.set_design(json.loads((tmp_path / "x" / "design.json").read_text())["design"])
    env.reset(seed=0)
    env.set_state(env.init_qpos, env.init_qvel)  # the keyframe: no reset noise
    want = [env._get_obs()]
    for action in actions:
        want.append(env.step(action)[0])
    scale = np.maximum(1.0, np.abs(np.array(want)))
    np.testing.assert_allclose(observations / scale, np.array(want) / scale, atol=1e-6)


@pytest.mark.parametrize("command", ["export", "video"])
def test_a_missing_run_is_named_as_the_one_run_the_command_takes(command, tmp_path, capsys):
    missing = tmp_path / "nowhere"
    extra = ["--out", str(tmp_path / "x")] if command == "export" else []
    assert cli_main([command, str(missing), *extra]) == 2
    err = capsys.readouterr().err
    assert f"{missing} does not exist; expected a run directory\n" in err


def test_policy_json_names_the_calls_after_a_step_and_no_recipe_it_cannot_vouch_for(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from cosil.runs import export

    for robot, after in (("humanoid", ["mj_rnePostConstraint"]), ("walker", [])):
        run = fabricate(tmp_path / robot, robot)
        assert cli_main(["export", str(run), "--out", str(tmp_path / f"x-{robot}")]) == 0
        spec = json.loads((tmp_path / f"x-{robot}" / "policy.json").read_text())
        assert spec["observation"]["after_step"] == after
    # A robot that observes otherwise than its declared parts: no source is written.
    env = _env("walker")
    monkeypatch.setattr(type(env), "_robot_obs", lambda self: np.zeros(17))
    config = json.loads((tmp_path / "walker" / "config.json").read_text())
    info = export._policy_info(env, read_policy(tmp_path / "walker", 0, config))
    assert all(part["source"] is None for part in info["observation"]["layout"])
    assert "not declared" in info["observation"]["from_mujoco"]
