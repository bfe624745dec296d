#!/bin/bash
# The Walker study: run (or continue) with `bash ~/studies/walker/run.sh`; every sweep resumes,
# skipping finished runs. Frozen code: ~/studies/walker/code (git archive of the commit in
# code/COMMIT), installed (not editable) in ~/studies/walker/venv.
set -u
# Started with setsid, the study is a scheduling group of its own, where nice alone does not
# yield to other work; lower the group's weight too (Linux autogroups).
echo 19 > /proc/self/autogroup 2>/dev/null || true
cd ~/studies/walker
COSIL=~/studies/walker/venv/bin/cosil
COMMON=(--preset paper --parallel 2 --cache-dir cache
  --bootstrap-designs 5 --designs 5 --episodes-per-design 30
  --expert-episodes 100 --buffer-capacity 400000)
# 1. CoSIL against Co-Adaptation, 6 paired seeds (per seed one shared expert and bootstrap),
#    two seeds per sweep so that finished pairs accumulate.
for seeds in 0-1 2-3 4-5; do
  nice -n 19 $COSIL sweep --robots walker --methods cosil coadapt --seeds $seeds --out main "${COMMON[@]}"
done
# 2. The Fig. 2 ablation on seeds 0-2: COIL and CoSIL without demonstration updates.
nice -n 19 $COSIL sweep --robots walker --methods cosil-no-update coil --seeds 0-2 --out ablation "${COMMON[@]}"
