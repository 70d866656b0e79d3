#!/usr/bin/env bash
# MuJoCo's own two-core scaling on the MPC scenes (bench/mj_threads.c), beside
# `hammerlab bench mpc`: one thread pinned to a core, one unpinned, two threads,
# ROUNDS times (default 3). Needs libmujoco-dev (make deps) and the MPC assets.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
rounds="${1:-3}"
exe="${TMPDIR:-/tmp}/hammerlab-mj_threads"
cc -O2 bench/mj_threads.c -o "$exe" -lmujoco -pthread
hand=assets/hand/hand/manipulate_block.xml
[ -f "$hand" ] || { echo "bench/mj_threads.sh: $hand missing: run 'make assets'" >&2; exit 1; }
echo "# bench/mj_threads.sh $rounds · $(date -u '+%Y-%m-%d %H:%M UTC') · $(nproc) cores · $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
for r in $(seq 1 "$rounds"); do
  # The hand task's shape: 10 rollouts of 125 mj_steps, 5 system steps per planning step.
  echo "pinned   $(taskset -c 0 "$exe" "$hand" 50 10 125 5 1)"
  echo "unpinned $("$exe" "$hand" 50 10 125 5 1)"
  echo "two      $("$exe" "$hand" 50 10 125 5 2)"
done
