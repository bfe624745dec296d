#!/bin/bash
# The Walker design-search study: run (or continue) with
#   bash ~/studies/walker-design-search/run.sh
# (this file, copied there). Every sweep resumes, skipping finished runs. Frozen code:
# ~/studies/walker-design-search/code (git archive of the commit in code/COMMIT), installed
# (not editable) in ~/studies/walker-design-search/venv.
#
# Two lanes, one core each, in three phases. Phase 1 asks the first question on all six seeds:
# Co-Adaptation (its sweep also makes the seed's shared expert and bootstrap), then random
# designs (Co-Adaptation's learner, each next design uniform in the box). Phase 2 runs CoSIL on
# all six seeds and phase 3 CoSIL choosing by Q_RL alone (since 2026-12-24 01:35 UTC; before, a
# seed's two ran in turn). Lane A takes seeds 0, 2, 4 and lane B seeds 1, 3, 5, so a seed's
# sweeps never run side by side. (Until 19:20 UTC on 2026-12-23 each lane ran a seed's four
# variants in turn; the order changes no result, since every run's inputs come from its seed.)
# Each variant and seed is a sweep folder of its own (VARIANT/seedS: one writer per sweep); all
# share one cache, so per seed the four start from the same expert and the same five bootstrap
# designs (bit-identical).
set -u
# Started with setsid, the study is a scheduling group of its own, where nice alone does not
# yield to other work; lower the group's weight too (Linux autogroups).
echo 19 > /proc/self/autogroup 2>/dev/null || true
cd ~/studies/walker-design-search
COSIL=~/studies/walker-design-search/venv/bin/cosil
COMMON=(--robots walker --preset paper --parallel 1 --cpus-per-run 1 --cache-dir cache
  --bootstrap-designs 5 --designs 5 --episodes-per-design 30
  --expert-episodes 100 --buffer-capacity 400000)
phase1() {
  local s=$1
  # Co-Adaptation: PSO over Eq. 14 with omega_opt = 0, the candidate's own start states.
  nice -n 19 $COSIL sweep --methods coadapt --seeds $s --out coadapt/seed$s "${COMMON[@]}"
  # Random designs: Co-Adaptation's learner, each next design uniform in the box (one sample,
  # no surrogate choice): does the design search beat chance?
  nice -n 19 $COSIL sweep --methods coadapt --seeds $s --out random/seed$s \
    --optimiser random --random-samples 1 "${COMMON[@]}"
}
phase2() {
  local s=$1
  # CoSIL: PSO over Eq. 14 with omega_opt = 0.2 (the paper's Walker setting).
  nice -n 19 $COSIL sweep --methods cosil --seeds $s --out cosil/seed$s "${COMMON[@]}"
}
phase3() {
  local s=$1
  # CoSIL's learner choosing designs by Q_RL alone: what does Eq. 14's Q_IL term do?
  nice -n 19 $COSIL sweep --methods cosil --seeds $s --out cosil-qrl/seed$s --omega-opt 0 "${COMMON[@]}"
}
lane() {
  for s in "$@"; do phase1 "$s"; done
  for s in "$@"; do phase2 "$s"; done
  for s in "$@"; do phase3 "$s"; done
}
lane 0 2 4 > lane-a.log 2>&1 &
lane 1 3 5 > lane-b.log 2>&1 &
wait
