"""Probes of ``cosil export``, ``cosil.load_policy`` and ``examples/run_exported.py`` with
hostile and broken input: an ``--out`` holding links, FIFOs or folders, or inside the run; a full
disk or Ctrl-C mid-export; a run whose config, designs or policies are damaged or forged; an
exported bundle with pickled, wrong, NaN or bomb-sized arrays, files that are links or FIFOs, or
a ``design.json`` naming a module to import. Each case exits 0 or 2 with at most one error line
naming the path and no traceback; nothing outside the folders it names changes, nothing is
written through a link, and a failed export leaves an earlier one exactly as it was.
"""

from __future__ import annotations

import errno
import io
import json
import os
import shutil
import sys
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np
import pytest
import run_exported  # examples/, on the path in conftest
from test_probe_matrix import MUTATIONS, check_error, prepared, snapshot
from test_probe_readers import no_hang

import cosil
from cosil.agents.networks import GaussianPolicy
from cosil.cli import main as cli_main
from cosil.coadapt.presets import make_config
from cosil.runs import outdir
from cosil.runs.checkpoint import load_tree, save_tree
from cosil.runs.export import EXPORT_FILES, export_design
from cosil.runs.metrics import DesignLog, EpisodeLog
from cosil.runs.policy_io import policy_path, save_policy
from cosil.runs.rundir import RunDir

POLICY = "policies/design-0001.cosil"  # the best design's


def write_finished_run(path: Path) -> Path:
    """A finished smoke-preset run as cosil's own writers leave it, without the training (a
    smoke training costs ~25 s of CPU; export reads nothing training adds): two designs of 3
    episodes, each with a freshly initialised policy saved as a run saves its policies."""
    config = make_config("halfcheetah", "coadapt", "smoke", cache_dir=str(path.parent / "c"))
    flat = config.to_dict()
    env = cosil.envs.make("halfcheetah", design_bounds=tuple(flat["design_bounds"])).unwrapped
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    hidden, rng = tuple(flat["hidden_sizes"]), np.random.default_rng(0)
    run = RunDir.create(path, flat)
    with EpisodeLog(run.metrics_path) as episodes, DesignLog(run.designs_path) as designs:
        for did, score in enumerate((3.0, 5.0)):
            design = rng.uniform(env.design_space.low, env.design_space.high)
            for e in range(3):
                row = {"design_id": did, "episode": 3 * did + e, "env_return": score}
                row |= {"il_return": 0.0, "episode_length": 25, "unstable": False}
                episodes.append(row, wall_time=time.time())
            designs.append(did, design, score, 3, None, phase="optimised")
            net = GaussianPolicy(hidden, act_dim)
            params = net.init(jax.random.key(did), np.zeros(obs_dim, np.float32))
            save_policy(path, did, params, hidden, design, act_dim=act_dim)
    run.set_status("completed")
    run.release()
    return path


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    return write_finished_run(tmp_path_factory.mktemp("finished") / "run")


@pytest.fixture
def run(finished: Path, tmp_path: Path) -> Path:
    shutil.copytree(finished, tmp_path / "run", ignore=shutil.ignore_patterns(".lock"))
    (tmp_path / "victims").mkdir()
    return tmp_path / "run"


def export(capsys, run: Path, out: Path | str, *flags: str) -> tuple[int, str]:
    """``cosil export`` in-process: its exit code and its one error line (or "")."""
    with no_hang(30):
        code = cli_main(["export", str(run), *flags, "--out", str(out)])
    err = capsys.readouterr().err
    assert code in (0, 2) and "Traceback" not in err, err
    errors = [line for line in err.splitlines() if line.startswith("cosil: error:")]
    assert len(errors) == (code == 2), err
    return code, errors[0] if errors else ""


def best_design(run: Path) -> list[float]:
    """Design 1's vector, as designs.jsonl records it."""
    return json.loads((run / "designs.jsonl").read_text().splitlines()[1])["design"]


def rewrite(path: Path, data: bytes) -> None:
    path.unlink()
    path.write_bytes(data)


def edit_json(path: Path, **fields: object) -> None:
    rewrite(path, json.dumps(json.loads(path.read_text()) | fields).encode())


def edit_design(run: Path, design: list[float], policy_too: bool) -> None:
    """Design 1 recorded as ``design`` in designs.jsonl (and in its policy file)."""
    lines = (run / "designs.jsonl").read_text().splitlines()
    lines[1] = json.dumps(json.loads(lines[1]) | {"design": design})
    rewrite(run / "designs.jsonl", ("\n".join(lines) + "\n").encode())
    if policy_too:
        edit_policy(run, lambda tree: tree.__setitem__("design", np.asarray(design)))


def edit_policy(run: Path, change: Callable[[dict], object]) -> None:
    path = run / POLICY
    tree = load_tree(path)
    change(tree)
    path.unlink()
    save_tree(path, tree)


# --- (a) the export folder ---------------------------------------------------------------


def plant(path: Path, kind: str, victims: Path) -> None:
    path.unlink(missing_ok=True)
    if kind == "link":
        (victims / path.name).write_text("a victim's file\n")
        path.symlink_to(victims / path.name)
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        path.mkdir()
        (path / "inside").write_text("x\n")


@pytest.mark.parametrize(
    ("name", "kind"),
    [
        ("design.json", "link"),
        ("robot.xml", "fifo"),
        ("policy.json", "folder"),
        ("policy.npz", "link"),
        (".policy.json.1a2b.tmp", "folder"),
    ],
)
def test_an_earlier_export_holding_what_cosil_never_writes_is_left_alone(
    run, tmp_path, capsys, name, kind
) -> None:
    out = tmp_path / "out"
    assert export(capsys, run, out, "--design", "0")[0] == 0
    plant(out / name, kind, tmp_path / "victims")
    before = snapshot(tmp_path)
    code, err = export(capsys, run, out)
    assert code == 2 and str(out / name) in err, err
    assert snapshot(tmp_path) == before  # not one file replaced, nothing through the link


@pytest.mark.parametrize("earlier", [True, False], ids=["over-an-export", "new"])
@pytest.mark.parametrize("failure", ["disk-full", "ctrl-c"])
def test_a_failed_export_leaves_what_was_there(
    run, tmp_path, capsys, monkeypatch, earlier, failure
) -> None:
    out = tmp_path / "out"
    if earlier:
        assert export(capsys, run, out, "--design", "0")[0] == 0
    before = snapshot(tmp_path)
    real = os.fsync
    cause = OSError(errno.ENOSPC, "No space left on device") if failure == "disk-full" else None

    def fsync(fd: int) -> None:  # the disk fills (or Ctrl-C comes) as policy.json is flushed
        if "policy.json" in os.readlink(f"/proc/self/fd/{fd}"):
            raise cause or KeyboardInterrupt
        real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    if cause:
        code, err = export(capsys, run, out)
        assert code == 2 and "disk full" in err and str(out / "policy.json") in err, err
    else:
        with pytest.raises(KeyboardInterrupt):
            export_design(run, 1, best_design(run), 5.0, out)
    assert snapshot(tmp_path) == before  # the earlier export whole, or no folder; no leftovers


@pytest.mark.parametrize("swap", ["exchange", "two-renames"])
def test_an_earlier_export_is_replaced_whole(run, tmp_path, capsys, monkeypatch, swap) -> None:
    out = tmp_path / "out"
    assert export(capsys, run, out, "--design", "0")[0] == 0
    if swap == "two-renames":  # a file system without renameat2's exchange
        monkeypatch.setattr(outdir, "_exchange", lambda _a, _b: False)
    assert export(capsys, run, out, "--design", "1")[0] == 0
    assert sorted(os.listdir(out)) == sorted(EXPORT_FILES)
    assert sorted(os.listdir(tmp_path)) == ["out", "run", "victims"]
    assert json.loads((out / "design.json").read_text())["design_id"] == 1
    kernel = load_tree(run / POLICY)["policy"]["params"]["MLP_0"]["Dense_0"]["kernel"]
    with np.load(out / "policy.npz", allow_pickle=False) as weights:
        np.testing.assert_array_equal(weights["kernel_0"], kernel)


@pytest.mark.parametrize("inside", ["policies/x", "new"])
def test_an_export_inside_the_run_is_refused(run, tmp_path, capsys, inside) -> None:
    before = snapshot(run)
    code, err = export(capsys, run, run / inside)
    assert code == 2 and "inside the run directory" in err, err
    assert snapshot(run) == before


@pytest.mark.parametrize(
    ("out", "says"),
    [
        ("", "--out is empty"),
        ("run/config.json/x", "run/config.json is not a folder"),
        ("run/config.json", "is not a folder (a file)"),
        ("fifo", "is not a folder (a FIFO)"),
    ],
)
def test_an_out_that_cannot_be_a_folder_is_named(run, tmp_path, capsys, out, says) -> None:
    os.mkfifo(tmp_path / "fifo")
    before = snapshot(tmp_path)
    code, err = export(capsys, run, tmp_path / out if out else "")
    assert code == 2 and says in err, err
    assert snapshot(tmp_path) == before


# --- (b) the run's files -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("max_episode_steps", "</mujoco>"),
        ("max_episode_steps", 0),
        ("seed", {"a": [1, 2]}),
        ("method", "<include file='/etc/passwd'/>"),
        ("design_bounds", [2.0, 0.2]),
        ("robot", 'x"/><include file="/etc/passwd"/>'),
    ],
)
def test_config_fields_an_export_uses_are_checked(run, tmp_path, capsys, field, value) -> None:
    edit_json(run / "config.json", **{field: value})
    code, err = export(capsys, run, tmp_path / "out")
    assert code == 2 and field in err, err
    assert field == "robot" or f"{run}/config.json" in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("bounds", "scale", "says"),
    [
        ([1e-300, 2.0], 1e-300, "MuJoCo cannot build"),  # a geom of size 0
        ([0.2, 1e300], 1e200, "MuJoCo cannot write"),  # masses beyond float64
        (None, 50.0, "outside its bounds"),
    ],
)
def test_a_design_mujoco_cannot_use_is_named(run, tmp_path, capsys, bounds, scale, says) -> None:
    if bounds is not None:
        edit_json(run / "config.json", design_bounds=bounds)
    box = tuple(bounds or json.loads((run / "config.json").read_text())["design_bounds"])
    stock = cosil.envs.make("halfcheetah", design_bounds=box).unwrapped.default_design
    edit_design(run, (stock * scale).tolist(), policy_too=bounds is not None)
    code, err = export(capsys, run, tmp_path / "out")
    assert code == 2 and f"{run}/designs.jsonl: design 1" in err and says in err, err
    assert not (tmp_path / "out").exists()


def _layer(i: int, key: str, change: Callable[[np.ndarray], np.ndarray]):
    def edit(tree: dict) -> None:
        layer = tree["policy"]["params"]["MLP_0"][f"Dense_{i}"]
        layer[key] = change(layer[key].copy())

    return edit


def _nan(a: np.ndarray) -> np.ndarray:
    a.flat[0] = np.nan
    return a


def _inf(a: np.ndarray) -> np.ndarray:
    a.flat[-1] = np.inf
    return a


POLICY_CASES: dict[str, Callable[[dict], object]] = {
    "a NaN weight": _layer(0, "kernel", _nan),
    "an inf bias": _layer(2, "bias", _inf),
    "a design that is a dict": lambda t: t.__setitem__("design", {"a": 1}),
    "a design of ragged lists": lambda t: t.__setitem__("design", [[1.0, [2.0]], 3.0]),
    "a NaN design": lambda t: t.__setitem__("design", np.full(6, np.nan)),
    "22 observations": lambda t: (_layer(0, "kernel", lambda a: a[:22])(t),),
    "5 actions": lambda t: (
        _layer(2, "kernel", lambda a: a[:, :10])(t),
        _layer(2, "bias", lambda a: a[:10])(t),
    ),
}


@pytest.mark.parametrize("case", [*POLICY_CASES, "policies/ a link"])
def test_a_forged_policy_is_refused_by_export_and_load_policy(run, tmp_path, capsys, case) -> None:
    if case == "policies/ a link":
        shutil.move(run / "policies", tmp_path / "victims" / "policies")
        (run / "policies").symlink_to(tmp_path / "victims" / "policies")
        named = str(run / "policies")
    else:
        edit_policy(run, POLICY_CASES[case])
        named = str(policy_path(run, 1))
    code, err = export(capsys, run, tmp_path / "out")
    assert code == 2 and named in err, err
    with pytest.raises(ValueError, match="design-0001|policies") as caught:
        cosil.load_policy(run, "best")
    assert named in str(caught.value)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("design", [1.5, True, -1, "1.5", None, [1], "BEST"])
def test_load_policy_takes_best_last_or_a_design_id(run, design) -> None:
    with pytest.raises(ValueError, match="allowed: best, last or a design id"):
        cosil.load_policy(run, design)


def test_load_policy_names_what_is_not_a_run(run, tmp_path, capsys) -> None:
    assert export(capsys, run, tmp_path / "out")[0] == 0
    with pytest.raises(ValueError, match="is an export .* not a run directory"):
        cosil.load_policy(tmp_path / "out")
    with pytest.raises(ValueError, match="nothing does not exist; allowed: a run directory"):
        cosil.load_policy(tmp_path / "nothing")
    with pytest.raises(ValueError, match="config.json is not a folder"):
        cosil.load_policy(run / "config.json")


READS = ("config.json", "designs.jsonl", "metrics.csv", "meta.json", "status", "policies", POLICY)


@pytest.mark.parametrize("how", MUTATIONS)
@pytest.mark.parametrize("entry", READS)
def test_probe_what_export_reads(finished, tmp_path, capsys, entry, how) -> None:
    """The probe matrix's mutations of each file export reads: exit 0 or 2, one error line
    naming it, nothing outside the run changed; load_policy fails only with a ValueError."""
    run, victims = prepared(finished, tmp_path, entry, how)
    outside = snapshot(victims) | {"finished": str(snapshot(finished))}
    with no_hang(30):
        code = cli_main(["export", str(run), "--out", str(tmp_path / "out")])
    check_error(capsys.readouterr().err, code, entry)
    assert (tmp_path / "out").exists() == (code == 0)
    with no_hang(30):
        try:
            cosil.load_policy(run)
        except ValueError as exc:
            assert "\n" not in str(exc) and code == 2, exc
    assert snapshot(victims) | {"finished": str(snapshot(finished))} == outside


# --- (c) an exported bundle, read by examples/run_exported.py -------------------------------


@pytest.fixture(scope="module")
def bundle(finished, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bundle") / "best"
    export_design(finished, 1, best_design(finished), 5.0, out)
    return out


def _arrays(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / "policy.npz", allow_pickle=False) as weights:
        return dict(weights)


def _npz(folder: Path, change: Callable[[dict], object], **kwargs: object) -> None:
    arrays = _arrays(folder)
    change(arrays)
    (folder / "policy.npz").unlink()
    np.savez(folder / "policy.npz", **arrays, **kwargs)


class _Pickled:
    """Unpickling it would run ``touch MARKER``: it must never be unpickled."""

    marker = ""

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _member(folder: Path, header_shape: tuple[int, ...], payload: int) -> None:
    """``kernel_0.npy`` rewritten: a header declaring ``header_shape``, then ``payload``
    zero bytes, deflated (a small file that inflates to ``payload`` bytes)."""
    arrays = _arrays(folder)
    (folder / "policy.npz").unlink()
    with zipfile.ZipFile(folder / "policy.npz", "w", zipfile.ZIP_DEFLATED) as archive:
        for name, array in arrays.items():
            buffer = io.BytesIO()
            if name == "kernel_0":
                header = {"descr": "<f4", "fortran_order": False, "shape": header_shape}
                np.lib.format.write_array_header_1_0(buffer, header)
                buffer.write(bytes(payload))
            else:
                np.save(buffer, array)
            archive.writestr(f"{name}.npy", buffer.getvalue())


def _json(folder: Path, name: str, **fields: object) -> None:
    edit_json(folder / name, **fields)


def _layer0(folder: Path, **fields: object) -> None:
    spec = json.loads((folder / "policy.json").read_text())
    spec["layers"][0] |= fields
    rewrite(folder / "policy.json", json.dumps(spec).encode())


def _fifo(path: Path) -> None:
    path.unlink()
    os.mkfifo(path)


def _link(path: Path, victims: Path) -> None:
    shutil.move(path, victims / path.name)
    path.symlink_to(victims / path.name)


BUNDLE_CASES: dict[str, tuple[str, Callable[[Path, Path], object]]] = {
    # name: (the file the error names, the change to the bundle folder f, victims v)
    "npz pickled objects": (
        "policy.npz",
        lambda f, v: _npz(
            f, lambda a: a.__setitem__("kernel_0", np.array([_Pickled()])), allow_pickle=True
        ),
    ),
    "npz float64": (
        "policy.npz",
        lambda f, v: _npz(f, lambda a: a.update(kernel_0=a["kernel_0"].astype(np.float64))),
    ),
    "npz wrong shape": (
        "policy.npz",
        lambda f, v: _npz(f, lambda a: a.update(kernel_0=a["kernel_0"][:, :5])),
    ),
    "npz missing array": ("policy.npz", lambda f, v: _npz(f, lambda a: a.pop("bias_1"))),
    "npz NaN weight": (
        "policy.npz",
        lambda f, v: _npz(f, lambda a: a.update(kernel_0=_nan(a["kernel_0"].copy()))),
    ),
    "npz bomb": ("policy.npz", lambda f, v: _member(f, (23, 32), 8 << 20)),
    "npz huge declared shape": ("policy.npz", lambda f, v: _member(f, (10**6, 10**6), 64)),
    "npz garbage": ("policy.npz", lambda f, v: rewrite(f / "policy.npz", b"garbage\n" * 9)),
    "npz empty": ("policy.npz", lambda f, v: rewrite(f / "policy.npz", b"")),
    "npz missing": ("policy.npz", lambda f, v: (f / "policy.npz").unlink()),
    "npz link": ("policy.npz", lambda f, v: _link(f / "policy.npz", v)),
    "npz FIFO": ("policy.npz", lambda f, v: _fifo(f / "policy.npz")),
    "policy.json FIFO": ("policy.json", lambda f, v: _fifo(f / "policy.json")),
    "policy.json link": ("policy.json", lambda f, v: _link(f / "policy.json", v)),
    "policy.json garbage": ("policy.json", lambda f, v: rewrite(f / "policy.json", b"\xff\x00")),
    "policy.json a list": ("policy.json", lambda f, v: rewrite(f / "policy.json", b"[1]")),
    "weights elsewhere": (
        "policy.json",
        lambda f, v: _json(f, "policy.json", weights=str(v / "x.npz")),
    ),
    "weights up the tree": (
        "policy.json",
        lambda f, v: _json(f, "policy.json", weights="../x/policy.npz"),
    ),
    "a tanh layer": ("policy.json", lambda f, v: _layer0(f, activation="tanh")),
    "a layer of another name": ("policy.json", lambda f, v: _layer0(f, kernel="bias_1")),
    "a declared shape of 1e18": ("policy.json", lambda f, v: _layer0(f, shape=[10**9, 10**9])),
    "no layers": ("policy.json", lambda f, v: _json(f, "policy.json", layers=[])),
    "a mean of 1000": (
        "policy.json",
        lambda f, v: _json(f, "policy.json", output={"mean": [0, 1000]}),
    ),
    "env_id importing a module": (
        "design.json",
        lambda f, v: _json(f, "design.json", env_id="cosil_planted_probe:X-v0"),
    ),
    "another environment": (
        "design.json",
        lambda f, v: _json(f, "design.json", env_id="CartPole-v1"),
    ),
    "render_mode human": (
        "design.json",
        lambda f, v: _json(f, "design.json", env_kwargs={"render_mode": "human"}),
    ),
    "bounds the robot refuses": (
        "design.json",
        lambda f, v: _json(f, "design.json", env_kwargs={"design_bounds": [2.0, 0.2]}),
    ),
    "steps a string": ("design.json", lambda f, v: _json(f, "design.json", max_episode_steps="x")),
    "steps 1e30": ("design.json", lambda f, v: _json(f, "design.json", max_episode_steps=10**30)),
    "a NaN design": (
        "design.json",
        lambda f, v: _json(f, "design.json", design=[float("nan")] * 6),
    ),
    "a design out of bounds": (
        "design.json",
        lambda f, v: _json(f, "design.json", design=[9.0] * 6),
    ),
    "design.json FIFO": ("design.json", lambda f, v: _fifo(f / "design.json")),
    "design.json of 1 GiB": ("design.json", lambda f, v: os.truncate(f / "design.json", 1 << 30)),
    "design.json missing": ("design.json", lambda f, v: (f / "design.json").unlink()),
    "robot.xml including a file": (
        "robot.xml",
        lambda f, v: _xml(f, '<include file="/etc/passwd"/>'),
    ),
    "robot.xml naming a mesh": (
        "robot.xml",
        lambda f, v: _xml(f, f'<asset><mesh name="m" file="{v}/secret.stl"/></asset>'),
    ),
    "robot.xml naming a folder": ("robot.xml", lambda f, v: _xml(f, '<compiler meshdir="/"/>')),
    "robot.xml garbage": ("robot.xml", lambda f, v: rewrite(f / "robot.xml", b"<mujoco")),
    "robot.xml link": ("robot.xml", lambda f, v: _link(f / "robot.xml", v)),
    "robot.xml FIFO": ("robot.xml", lambda f, v: _fifo(f / "robot.xml")),
}


def _xml(folder: Path, element: str) -> None:
    """``element`` added first inside robot.xml's ``<mujoco>``."""
    text = (folder / "robot.xml").read_text()
    at = text.index(">", text.index("<mujoco")) + 1
    rewrite(folder / "robot.xml", (text[:at] + element + text[at:]).encode())


def run_example(monkeypatch, folder: Path) -> int:
    """``python examples/run_exported.py FOLDER --episodes 1``, in-process: its exit code."""
    monkeypatch.setattr(sys, "argv", ["run_exported.py", str(folder), "--episodes", "1"])
    with no_hang(30):
        try:
            return run_exported.main() or 0
        except SystemExit as exc:
            return exc.code if isinstance(exc.code, int) else 1


@pytest.mark.parametrize("case", BUNDLE_CASES)
def test_run_exported_refuses_a_hostile_bundle(bundle, tmp_path, capsys, monkeypatch, case) -> None:
    folder, victims, planted = tmp_path / "b", tmp_path / "victims", tmp_path / "planted"
    shutil.copytree(bundle, folder)
    victims.mkdir()
    planted.mkdir()
    (planted / "cosil_planted_probe.py").write_text(f"open({str(victims / 'IMPORTED')!r}, 'w')\n")
    monkeypatch.syspath_prepend(str(planted))
    monkeypatch.setattr(_Pickled, "marker", str(victims / "UNPICKLED"))
    named, change = BUNDLE_CASES[case]
    change(folder, victims)
    before = snapshot(tmp_path)
    code = run_example(monkeypatch, folder)
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("run_exported.py: error: ") and "\n" not in err, err
    assert str(folder / named) in err, err
    assert snapshot(tmp_path) == before  # nothing imported, unpickled or written


def test_run_exported_runs_an_intact_bundle(bundle, capsys, monkeypatch) -> None:
    assert run_example(monkeypatch, bundle) == 0
    assert capsys.readouterr().out.startswith("episode 0: return ")


# --- (d) the MJCF holds the model's numbers, nothing from the run's text ----------------------


def test_the_exported_mjcf_holds_nothing_from_the_runs_text(bundle) -> None:
    import xml.etree.ElementTree as ET

    import mujoco

    text = (bundle / "robot.xml").read_text()
    root = ET.fromstring(text)
    assert root.find(".//include") is None
    assert not [e for e in root.iter() if "file" in e.attrib]
    assert "coadapt" not in text and str(bundle.parent) not in text
    mujoco.MjModel.from_xml_path(str(bundle / "robot.xml"))  # plain MuJoCo loads it


def test_robot_xml_may_hold_what_only_looks_like_a_path(bundle, tmp_path) -> None:
    folder = tmp_path / "b"
    shutil.copytree(bundle, folder)
    _xml(folder, '<worldbody><light pos="0 0 2" dir="0 -0.7 -0.7"/></worldbody>')
    run_exported.check_model(folder / "robot.xml")  # a light's direction names no file
