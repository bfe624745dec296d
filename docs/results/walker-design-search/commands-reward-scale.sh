#!/bin/bash
# The reward-scale screen beside the study (run after it, 2026-12-24; cosil 0.6.0 at commit
# 82ba9072d1f964c457fb37882702d92b1dd1fc43, frozen and installed as commands.sh says). Two
# scripts, as they ran in ~/studies/walker-reward-scale: run.sh, then extend.sh (which waits
# for run.sh to end).

# ---- run.sh
# Reward-scale screen on the Walker design-search study's seeds: Co-Adaptation with the authors'
# reward scale (--reward-scale authors), up to its first design choice and that design's
# training (--designs 1), at the study's budget otherwise. Compared with the committed study's
# Co-Adaptation runs (paper scale) on the same seeds: the surrogate's rank correlation over the
# five bootstrap designs at the first choice, and the first chosen design's score.
set -u
echo 19 > /proc/self/autogroup 2>/dev/null || true
cd ~/studies/walker-reward-scale
COSIL=~/studies/walker-reward-scale/venv/bin/cosil
COMMON=(--robots walker --preset paper --parallel 1 --cpus-per-run 1 --cache-dir cache
  --bootstrap-designs 5 --designs 1 --episodes-per-design 30
  --expert-episodes 100 --buffer-capacity 400000 --reward-scale authors)
lane() {
  for s in "$@"; do
    nice -n 19 $COSIL sweep --methods coadapt --seeds $s --out coadapt-authors/seed$s "${COMMON[@]}"
  done
}
lane 0 2 4 > lane-a.log 2>&1 &
lane 1 3 5 > lane-b.log 2>&1 &
wait

# ---- extend.sh
# After the first-choice screen (run.sh): each seed's run extended to the study's 5 optimised
# designs (cosil resume --designs 5), so the surrogate's rank correlation under the authors'
# reward scale is measured at all five design choices, as the study's Co-Adaptation runs were.
set -u
echo 19 > /proc/self/autogroup 2>/dev/null || true
cd ~/studies/walker-reward-scale
COSIL=~/studies/walker-reward-scale/venv/bin/cosil
while pgrep -f "bash run.sh" > /dev/null; do sleep 30; done
lane() {
  for s in "$@"; do
    nice -n 19 $COSIL resume coadapt-authors/seed$s/walker-coadapt-seed$s --designs 5
  done
}
lane 0 2 4 > extend-a.log 2>&1 &
lane 1 3 5 > extend-b.log 2>&1 &
wait
