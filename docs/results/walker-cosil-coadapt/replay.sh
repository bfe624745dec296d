#!/bin/bash
# The controlled protocol of the Walker study, run after commands.sh's main comparison finished:
# on seeds 0-2, CoSIL trained on the designs Co-Adaptation chose and Co-Adaptation on CoSIL's
# (`--design-sequence`), with the same settings and the same shared experts and bootstraps
# (cache/), two runs at a time. Rerun to continue (a started run resumes).
# The code that runs it must compute what the main comparison's code computed (check: a smoke
# run's metrics.csv of both identical) so that the cache entries and the comparison stay valid.
set -u
# Started with setsid, the study is a scheduling group of its own, where nice alone does not
# yield to other work; lower the group's weight too (Linux autogroups).
echo 19 > /proc/self/autogroup 2>/dev/null || true
cd ~/studies/walker
COSIL=${COSIL:-~/studies/walker/venv-replay/bin/cosil}
COMMON=(--preset paper --cache-dir cache
  --bootstrap-designs 5 --designs 5 --episodes-per-design 30
  --expert-episodes 100 --buffer-capacity 400000)
one() {  # METHOD SEED SOURCE_METHOD
  local out=replay/walker-$1-on-$3-seed$2
  if [ -d "$out" ]; then nice -n 19 $COSIL resume "$out"
  else nice -n 19 $COSIL train walker --method "$1" --seed "$2" --out "$out" "${COMMON[@]}" \
    --design-sequence "main/walker-$3-seed$2/designs.jsonl"; fi
}
mkdir -p replay
for seed in 0 1 2; do
  one cosil "$seed" coadapt > "replay/cosil-on-coadapt-seed$seed.log" 2>&1 &
  one coadapt "$seed" cosil > "replay/coadapt-on-cosil-seed$seed.log" 2>&1 &
  wait
done
