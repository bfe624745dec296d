#!/bin/bash
# Does resetting the r_IL running statistics when the SAIL critic is pre-trained anew change a run?
# One short run each (HalfCheetah, CoSIL, quick preset, seed 0), the same expert (cached).
set -u
# Started with setsid, the study is a scheduling group of its own, where nice alone does not
# yield to other work; lower the group's weight too (Linux autogroups).
echo 19 > /proc/self/autogroup 2>/dev/null || true
cd "${STUDY_DIR:-$HOME/studies/ilnorm}"
COSIL=${COSIL:-cosil}
for variant in keep reset; do
  flag=--no-reset-il-norm; [ $variant = reset ] && flag=--reset-il-norm
  if [ -d $variant ]; then nice -n 19 $COSIL resume $variant
  else nice -n 19 $COSIL train halfcheetah --method cosil --preset quick --seed 0 $flag --out $variant --cache-dir cache; fi
done
