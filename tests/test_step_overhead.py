"""benchmarks/step_overhead.py runs and reports what docs/benchmarks.md's table quotes (no timing is
asserted: speed is only read from benchmark output, never judged by a test)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_step_overhead_reports_both_methods_and_the_flop_ratio():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "step_overhead.py"), "--rounds", "1",
         "--steps", "2", "--small"],
        capture_output=True, text=True, timeout=900,  # a guard against a hang
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-4000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    for method in ("cosil", "coadapt"):
        m = out[method]
        assert m["step_ms"] > 0 and m["update_ms"] > 0 and m["single_update_ms"] > 0
        # one round: the medians are that round's times, and the ratios are theirs
        assert abs(m["ratio"] - m["step_ms"] / m["update_ms"]) < 0.01
        assert abs(m["ratio_single"] - m["step_ms"] / m["single_update_ms"]) < 0.01
    # the methods share each round: the cost ratio is that round's step times'
    assert abs(out["cost_ratio"] - out["cosil"]["step_ms"] / out["coadapt"]["step_ms"]) < 0.01
    assert out["cost_ratio_range"] == [out["cost_ratio"]] * 2
    assert (
        abs(out["update_cost_ratio"] - out["cosil"]["update_ms"] / out["coadapt"]["update_ms"])
        < 0.01
    )
    # CoSIL's fused update adds the SAIL critic and the IL critics to SAC's: more FLOPs
    assert 1.2 < out["flop_ratio"] < 4
    assert out["clock"] == "wall" and out["device"].startswith("cpu")
