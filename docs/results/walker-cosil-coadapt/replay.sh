#!/bin/bash
# The controlled protocol of the Walker study, run after commands.sh finished: on seeds 0-2,
# CoSIL trained on the designs Co-Adaptation chose and Co-Adaptation on CoSIL's
# (`--design-sequence`), with the same settings and the same shared experts and bootstraps
# (cache/). Two runs at a time, each pinned to one core as `cosil sweep` pins its jobs (XLA
# then runs single-threaded, as in the main comparison), packed so that neither core waits
# long for the other (the CoSIL runs take about 6x Co-Adaptation's); rerun to continue (a
# started run resumes, a finished one is skipped).
# The code that runs it must compute what the main comparison's code computed (check: a smoke
# run's metrics.csv of both identical) so that the cache entries and the comparison stay valid.
set -u
# Started with setsid, the study is a scheduling group of its own, where nice alone does not
# yield to other work; lower the group's weight too (Linux autogroups).
echo 19 > /proc/self/autogroup 2>/dev/null || true
cd ~/studies/walker
export COSIL=${COSIL:-~/studies/walker/venv-replay/bin/cosil}
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
one() {  # CPU METHOD SEED SOURCE_METHOD
  local cpu=$1; shift
  local out=replay/walker-$1-on-$3-seed$2 log=replay/$1-on-$3-seed$2.log
  local common=(--preset paper --cache-dir cache --bootstrap-designs 5 --designs 5
    --episodes-per-design 30 --expert-episodes 100 --buffer-capacity 400000)
  if [ -f "$out/status" ] && [ "$(head -n 1 "$out/status")" = completed ]; then return 0; fi
  if [ -d "$out" ]; then taskset -c "$cpu" nice -n 19 "$COSIL" resume "$out" >> "$log" 2>&1
  else taskset -c "$cpu" nice -n 19 "$COSIL" train walker --method "$1" --seed "$2" \
    --out "$out" "${common[@]}" --design-sequence "main/walker-$3-seed$2/designs.jsonl" \
    >> "$log" 2>&1; fi
}
mkdir -p replay
{ one 0 cosil 0 coadapt; one 0 cosil 2 coadapt; } &
{ one 1 cosil 1 coadapt; for seed in 0 1 2; do one 1 coadapt $seed cosil; done; } &
wait
