#!/bin/bash
# The exact commands of this study, run from a clone at the commit in meta.json.
# 1. The sweep: 4 seeds x {CoSIL, Co-Adaptation} on HalfCheetah, two runs at a time on 2 cores.
#    Per seed the expert and the 5 bootstrap designs are prepared once and shared by both methods.
cosil sweep --robots halfcheetah --methods cosil coadapt --seeds 0-3 \
  --preset quick --parallel 2 --out study/hc --cache-dir study/cache \
  --bootstrap-designs 5 --designs 4 --episodes-per-design 12
# 2. The report (figures, statistics, strips, videos) committed here under report/.
cosil report study/hc --out docs/results/halfcheetah-cosil-coadapt/report
# 3. PSO with clip against periodic bounds on each run's final critics (design_exploration.json).
python benchmarks/design_exploration.py study/hc --keys 8
