"""Recompute every number of this folder's README from the two runs' committed files.

    python docs/results/il-norm-reset/recompute.py

``keep``: the r_IL running statistics carry over design changes (the authors' behaviour, the
default); ``reset``: ``--reset-il-norm``, reset whenever the SAIL critic is pre-trained anew.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
VARIANTS = ("keep", "reset")


def designs(variant: str) -> list[dict]:
    lines = (HERE / variant / "designs.jsonl").read_text().splitlines()
    return [json.loads(line) for line in lines if line.strip()]


def returns(variant: str) -> dict[int, list[float]]:
    out: dict[int, list[float]] = {}
    with open(HERE / variant / "metrics.csv", newline="") as f:
        for row in csv.DictReader(f):
            out.setdefault(int(row["design_id"]), []).append(float(row["env_return"]))
    return out


def last_diagnostics(variant: str) -> dict[int, dict[str, float]]:
    """Per design, the r_IL diagnostics of its last episode."""
    keys = ("online_reward_il", "online_reward_il_std", "online_raw_reward_il", "online_q_il")
    out = {}
    with open(HERE / variant / "diagnostics.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row["online_reward_il"]:
                out[int(row["design_id"])] = {k: float(row[k]) for k in keys}
    return out


def main() -> None:
    for v in VARIANTS:
        config = json.loads((HERE / v / "config.json").read_text())
        print(f"{v}: reset_il_norm={config['reset_il_norm']}, preset {config['preset']}, "
              f"{config['bootstrap_designs']} bootstrap + {config['designs']} optimised designs "
              f"x {config['episodes_per_design']} episodes, seed {config['seed']}")  # fmt: skip
    d = {v: designs(v) for v in VARIANTS}
    r = {v: returns(v) for v in VARIANTS}
    diag = {v: last_diagnostics(v) for v in VARIANTS}
    print("\ndesign  phase      same design  score keep  score reset  reset - keep  "
          "same episode returns")  # fmt: skip
    for keep, reset in zip(d["keep"], d["reset"], strict=True):
        i = keep["design_id"]
        same = keep["design"] == reset["design"]
        diff = reset["score"] - keep["score"]
        equal = r["keep"][i] == r["reset"][i]
        print(f"{i:6d}  {keep['phase']:9s}  {same!s:11s}  {keep['score']:10.1f}  "
              f"{reset['score']:11.1f}  {diff:+12.1f}  {equal}")  # fmt: skip
    print("\nr_IL at each design's last episode (normalised mean/std, raw mean, Q_IL):")
    for i in sorted(diag["keep"]):
        for v in VARIANTS:
            x = diag[v][i]
            print(f"  design {i} {v:5s}: reward_il {x['online_reward_il']:.3f} "
                  f"(std {x['online_reward_il_std']:.3f}), raw {x['online_raw_reward_il']:.2f}, "
                  f"q_il {x['online_q_il']:.3f}")  # fmt: skip
    best = {v: max(x["score"] for x in d[v]) for v in VARIANTS}
    print(f"\nbest design score: keep {best['keep']:.1f}, reset {best['reset']:.1f}")


if __name__ == "__main__":
    main()
