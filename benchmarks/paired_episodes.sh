#!/usr/bin/env bash
# Paired episode times of two checkouts, alternating A B A B on the same machine:
#   bash benchmarks/paired_episodes.sh /path/to/old/checkout /path/to/new/checkout [rounds]
# This checkout's episode_time.py runs against each tree's cosil (PYTHONPATH). Each line: the
# checkout, then the JSON. Compare only lines of one call.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
python="${PYTHON:-$here/../.venv/bin/python}"
for _ in $(seq "${3:-2}"); do
  for tree in "$1" "$2"; do
    echo "$tree $(cd "$here" && PYTHONPATH="$tree" "$python" episode_time.py 2>/dev/null | tail -1)"
  done
done
