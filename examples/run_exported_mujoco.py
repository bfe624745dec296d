"""Drive an exported design with its policy using numpy and MuJoCo alone (no cosil, no JAX).

    cosil export runs/walker-cosil-seed0 --design best --out walker-best
    python examples/run_exported_mujoco.py walker-best --steps 1000

``robot.xml`` is the model, its keyframe ``start`` the design's start state (no reset noise);
``policy.npz`` and ``policy.json`` give the network, and ``policy.json``'s observation layout
says how to build the observation from ``MjData`` (each part's field, first row and clip, the
design last). Each step applies ``tanh(mean)`` to ``ctrl`` for ``frame_skip`` physics steps
(``design.json``). It prints how far the robot went along x; the reward and the end of an
episode are the robot's (its environment's docstring), which this script does not need.

Read only bundles you trust or that ``examples/run_exported.py`` has accepted (it checks every
file, and that ``robot.xml`` names no other file for MuJoCo to read): this script keeps to the
point (``np.load`` without pickle, no other checks).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco
import numpy as np

#: the MuJoCo calls policy.json's ``after_step`` may name (nothing else is looked up by name)
AFTER_STEP = {"mj_rnePostConstraint": mujoco.mj_rnePostConstraint}


def load(folder: Path) -> tuple[mujoco.MjModel, dict, dict, list[tuple[np.ndarray, np.ndarray]]]:
    """The model, design.json, policy.json and the layers (kernel, bias) in order."""
    model = mujoco.MjModel.from_xml_path(str(folder / "robot.xml"))
    design = json.loads((folder / "design.json").read_text())
    spec = json.loads((folder / "policy.json").read_text())
    with np.load(folder / "policy.npz", allow_pickle=False) as weights:
        layers = [(weights[lay["kernel"]], weights[lay["bias"]]) for lay in spec["layers"]]
    return model, design, spec, layers


def observe(data: mujoco.MjData, spec: dict, design: list[float]) -> np.ndarray:
    """The observation ``policy.json`` describes, from ``data``."""
    parts = []
    for part in spec["observation"]["layout"]:
        source = part["source"]
        if source is None:
            raise SystemExit(f"{part['name']}: this robot's export does not say how to build it")
        if "field" not in source:  # the design, last
            parts.append(np.asarray(design, dtype=np.float64))
            continue
        values = np.asarray(getattr(data, source["field"]))[source["rows_from"] :].ravel()
        parts.append(values if source["clip"] is None else np.clip(values, *_both(source)))
    return np.concatenate(parts)


def _both(source: dict) -> tuple[float, float]:
    return -source["clip"], source["clip"]


def act(layers: list[tuple[np.ndarray, np.ndarray]], obs: np.ndarray) -> np.ndarray:
    """The deterministic action: ReLU between the layers, tanh of the mean at the end."""
    x = obs.astype(np.float32)
    for i, (kernel, bias) in enumerate(layers):
        x = x @ kernel + bias
        if i < len(layers) - 1:
            x = np.maximum(x, 0.0)
    return np.tanh(x[: layers[-1][1].size // 2])


def rollout(folder: Path, steps: int) -> tuple[np.ndarray, np.ndarray, float]:
    """``steps`` env steps from the start keyframe: the observations (``steps + 1``), the
    actions (``steps``) and how far the root went along x (m)."""
    model, design, spec, layers = load(folder)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(design["start_keyframe"]).id)
    mujoco.mj_forward(model, data)
    after = [AFTER_STEP[name] for name in spec["observation"]["after_step"]]
    start, observations, actions = float(data.qpos[0]), [observe(data, spec, design["design"])], []
    for _ in range(steps):
        action = act(layers, observations[-1])
        data.ctrl[:] = action
        mujoco.mj_step(model, data, nstep=design["frame_skip"])
        for call in after:  # e.g. contact forces (cfrc_ext): stale after mj_step alone
            call(model, data)
        observations.append(observe(data, spec, design["design"]))
        actions.append(action)
    return np.array(observations), np.array(actions), float(data.qpos[0]) - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="the folder cosil export wrote")
    parser.add_argument("--steps", type=int, default=1000, help="env steps (default 1000)")
    args = parser.parse_args(argv)
    design = json.loads((args.folder / "design.json").read_text())
    observations, _, moved = rollout(args.folder, args.steps)
    seconds = args.steps * design["frame_skip"] * design["timestep"]
    print(
        f"{design['robot']} design {design['design_id']}: {args.steps} steps ({seconds:.1f} s "
        f"simulated), the root moved {moved:+.2f} m along x; {observations.shape[1]} numbers an "
        f"observation, all finite: {bool(np.isfinite(observations).all())}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
